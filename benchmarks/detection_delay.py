"""Detection delay of dpfdi's mean CUSUM against the optimum and against peers.

Method
------
The residual is white N(0, 1) (a normalised residual); a bias of ``delta`` standard deviations
appears at a change point. Every detector is tuned to the same false-alarm average run length,
``ARL0 = 1e4`` samples, by bisection of its single threshold parameter on ``log ARL0``, measured
by simulation with a fixed seed (common random numbers across the bisection steps) and a
restart after each false alarm, so that ``ARL0 = samples / alarms``. The tuned value is then
checked on a fresh, independently seeded series.

Detectors:

1. dpfdi's :class:`~dpfdi.detect.cusum.MeanCusum` (design shifts 1, 2, 3, 5; size unknown);
2. the optimal two-sided CUSUM that knows ``delta`` (reference ``delta/2``), tuned per ``delta``;
3. river's ``drift.PageHinkley`` (two-sided, ``delta = 0.5`` = dpfdi's smallest reference,
   ``alpha = 1``, ``min_instances = 10``; ``threshold`` tuned);
4. river's ``drift.ADWIN`` (``clock = 1`` so that it tests after every sample, other parameters
   at their defaults; ``delta`` tuned);
5. the paper's fixed-tolerance rule: alarm when the mean of the last 10 samples leaves
   ``[-tol, tol]`` (``tol`` tuned).

Each trial runs a fresh detector over ``BURN_IN`` fault-free samples (so the statistic is in its
steady state, not at its zero start), then over at most ``CAP`` faulty ones. With ``nu`` the
index of the last fault-free sample, the delay is ``alarm index - nu`` (an alarm on the first
faulty sample counts 1, as in Lorden's ``E[T - nu | T > nu]``). Trials with an alarm before the
change are discarded; a missing alarm counts as ``CAP``. All detectors see the same residuals.

Siegmund's approximation of the optimal delay (REFERENCE §4), ``sigma = 1``, ``gamma = ARL0``:
``(2/delta²)·[ln(gamma·delta²/2) - 1]``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from river import drift
from river.base import DriftDetector
from scipy.optimize import brentq

from dpfdi.detect.base import SequentialTest, first_alarm
from dpfdi.detect.calibration import threshold_for
from dpfdi.detect.cusum import MeanCusum, cusum_run_length, one_sided_cusum

FloatArray = NDArray[np.float64]

TARGET_RUN_LENGTH = 1e4
SHIFTS: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 5.0)
BURN_IN = 500
CAP = 2000
TRIALS = 1000
WINDOW = 10
VECTORISED_SAMPLES = 10_000_000  # about 1 000 false alarms: ARL0 to about ±3 %
RIVER_SAMPLES = 1_000_000  # about 100 false alarms: ARL0 to about ±10 %
RATIO_LIMIT = 1.3
SEED = 20240611


class KnownShiftCusum(SequentialTest):
    """Two-sided CUSUM with the reference ``shift / 2`` of a known shift (the optimum)."""

    name = "oracle"

    def __init__(self, threshold: float, shift: float) -> None:
        self._threshold = float(threshold)
        self.reference = float(shift) / 2.0
        self._upper = 0.0
        self._lower = 0.0

    @property
    def threshold(self) -> float:
        return self._threshold

    @property
    def statistic(self) -> float:
        return max(self._upper, self._lower)

    def update(self, value: float) -> bool:
        self._upper = max(0.0, self._upper + value - self.reference)
        self._lower = max(0.0, self._lower - value - self.reference)
        return self.statistic >= self._threshold

    def reset(self) -> None:
        self._upper = self._lower = 0.0

    def get_state(self) -> dict[str, object]:
        return {"upper": self._upper, "lower": self._lower}

    def set_state(self, state: dict[str, object]) -> None:
        self._upper = float(state["upper"])  # type: ignore[arg-type]
        self._lower = float(state["lower"])  # type: ignore[arg-type]

    def run(self, values: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=float)
        upper = one_sided_cusum(x, self.reference, self._upper)
        lower = one_sided_cusum(-x, self.reference, self._lower)
        if len(x):
            self._upper, self._lower = float(upper[-1]), float(lower[-1])
        return np.maximum(upper, lower)


class MovingMeanTolerance(SequentialTest):
    """The fixed-tolerance check ``|mean of the last window samples| > tolerance``.

    The check starts once the window is full, also after a reset.
    """

    name = "tolerance"

    def __init__(self, tolerance: float, window: int = WINDOW) -> None:
        self._threshold = float(tolerance)
        self.window = int(window)
        self._history: FloatArray = np.empty(0)
        self._statistic = 0.0

    @property
    def threshold(self) -> float:
        return self._threshold

    @property
    def statistic(self) -> float:
        return self._statistic

    def update(self, value: float) -> bool:
        return bool(self.run(np.array([value]))[-1] >= self._threshold)

    def reset(self) -> None:
        self._history = np.empty(0)
        self._statistic = 0.0

    def get_state(self) -> dict[str, object]:
        return {"history": self._history.tolist(), "statistic": self._statistic}

    def set_state(self, state: dict[str, object]) -> None:
        self._history = np.asarray(state["history"], dtype=float)
        self._statistic = float(state["statistic"])  # type: ignore[arg-type]

    def run(self, values: FloatArray) -> FloatArray:
        joined = np.concatenate([self._history, np.asarray(values, dtype=float)])
        sums = np.concatenate([[0.0], np.cumsum(joined)])
        out = np.zeros(len(joined))
        full = np.arange(self.window - 1, len(joined))
        out[full] = np.abs(sums[full + 1] - sums[full + 1 - self.window]) / self.window
        out = out[len(self._history) :]
        self._history = joined[-(self.window - 1) :] if self.window > 1 else np.empty(0)
        if len(out):
            self._statistic = float(out[-1])
        return out


TestFactory = Callable[[float], SequentialTest]
RiverFactory = Callable[[float], DriftDetector]


@dataclass(frozen=True)
class Detector:
    """A detector to tune: its factory and the bracket of its threshold parameter."""

    name: str
    parameter: str
    low: float
    high: float
    increasing: bool  # ARL0 grows with the parameter
    logarithmic: bool  # bisect on log(parameter)
    test: TestFactory | None = None
    river: RiverFactory | None = None


@dataclass(frozen=True)
class Tuned:
    """A tuned parameter, with ARL0 on the tuning series and on a fresh one."""

    detector: Detector
    value: float
    run_length: float
    alarms: int
    check_run_length: float
    check_alarms: int
    samples: int


@dataclass(frozen=True)
class Delay:
    """Mean detection delay over the kept trials."""

    mean: float
    standard_error: float
    kept: int
    discarded: int
    missed: int


def run_length(detector: Detector, value: float, values: FloatArray) -> tuple[float, int]:
    """Empirical ARL0 ``(samples / alarms, alarms)``, restarting after each alarm."""
    alarms = 0
    if detector.river is not None:
        # river detectors reset themselves on the update after a detection.
        watcher = detector.river(value)
        for x in values.tolist():
            watcher.update(x)
            alarms += watcher.drift_detected
        return len(values) / max(alarms, 1), alarms
    assert detector.test is not None
    test = detector.test(value)
    chunk = int(TARGET_RUN_LENGTH) // 4
    position = 0
    while position < len(values):
        piece = values[position : position + chunk]
        index = first_alarm(test.run(piece), test.threshold)
        if index is None:
            position += len(piece)
            continue
        alarms += 1
        position += index + 1
        test.reset()
    return len(values) / max(alarms, 1), alarms


def tune(detector: Detector, seed: int, iterations: int = 14) -> Tuned:
    """Bisect the parameter on ``log ARL0`` until within the estimate's precision of target."""
    samples = RIVER_SAMPLES if detector.river is not None else VECTORISED_SAMPLES
    tolerance = 0.05 if detector.river is not None else 0.02
    values = np.random.default_rng(seed).standard_normal(samples)
    forward: Callable[[float], float] = math.log if detector.logarithmic else float
    backward: Callable[[float], float] = math.exp if detector.logarithmic else float
    sign = 1.0 if detector.increasing else -1.0
    points: list[tuple[float, float, int]] = []

    def error(u: float) -> float:
        arl, alarms = run_length(detector, backward(u), values)
        points.append((backward(u), arl, alarms))
        return sign * math.log(arl / TARGET_RUN_LENGTH)

    low, high = forward(detector.low), forward(detector.high)
    low_error, high_error = error(low), error(high)
    for _ in range(8):  # widen the bracket until it holds the target
        if low_error > 0.0:
            low, high, high_error = low - (high - low), low, low_error
            low_error = error(low)
        elif high_error < 0.0:
            low, high, low_error = high, high + (high - low), high_error
            high_error = error(high)
        else:
            break
    for _ in range(iterations):
        if min(abs(low_error), abs(high_error)) <= tolerance:
            break
        middle = 0.5 * (low + high)
        middle_error = error(middle)
        if middle_error < 0.0:
            low, low_error = middle, middle_error
        else:
            high, high_error = middle, middle_error
    value, arl, alarms = min(points, key=lambda p: abs(math.log(p[1] / TARGET_RUN_LENGTH)))
    check = np.random.default_rng(seed + 1).standard_normal(samples)
    check_arl, check_alarms = run_length(detector, value, check)
    return Tuned(detector, value, arl, alarms, check_arl, check_alarms, samples)


def alarm_index(detector: Detector, value: float, values: FloatArray) -> int | None:
    """First alarm of a fresh detector on ``values``, or ``None``."""
    if detector.river is not None:
        watcher = detector.river(value)
        for index, x in enumerate(values.tolist()):
            watcher.update(x)
            if watcher.drift_detected:
                return index
        return None
    assert detector.test is not None
    test = detector.test(value)
    return first_alarm(test.run(values), test.threshold)


def detection_delay(tuned: Tuned, shift: float, noise: FloatArray) -> Delay:
    """Mean delay on the trials ``noise`` (one row each) with a bias from ``BURN_IN`` on."""
    fault = np.where(np.arange(noise.shape[1]) >= BURN_IN, shift, 0.0)
    delays: list[float] = []
    discarded = missed = 0
    for row in noise:
        index = alarm_index(tuned.detector, tuned.value, row + fault)
        if index is None:
            missed += 1
            delays.append(float(CAP))
        elif index < BURN_IN:
            discarded += 1
        else:
            delays.append(float(index - (BURN_IN - 1)))
    spread = float(np.std(delays, ddof=1) / math.sqrt(len(delays))) if len(delays) > 1 else 0.0
    return Delay(float(np.mean(delays)), spread, len(delays), discarded, missed)


def siegmund_delay(shift: float, run_length: float = TARGET_RUN_LENGTH) -> float:
    """Siegmund's approximation of the optimal CUSUM delay, ``sigma = 1`` (REFERENCE §4)."""
    information = shift**2 / 2.0
    return (math.log(run_length * information) - 1.0) / information


def oracle_threshold_guess(shift: float) -> float:
    """Threshold whose Brook–Evans two-sided ARL0 (half the one-sided one) is the target."""
    reference = shift / 2.0

    def gap(h: float) -> float:
        return math.log(cusum_run_length(h, reference) / (2.0 * TARGET_RUN_LENGTH))

    return float(brentq(gap, 0.5, 30.0))


def oracle(shift: float) -> Detector:
    def factory(h: float) -> SequentialTest:
        return KnownShiftCusum(h, shift)

    guess = oracle_threshold_guess(shift)
    return Detector(f"optimal δ={shift:g}", "h", guess - 0.5, guess + 0.5, True, False, factory)


def page_hinkley(threshold: float) -> DriftDetector:
    return drift.PageHinkley(
        min_instances=10, delta=0.5, threshold=threshold, alpha=1.0, mode="both"
    )


def adwin(delta: float) -> DriftDetector:
    return drift.ADWIN(delta=delta, clock=1)


def detectors() -> tuple[list[Detector], list[Detector]]:
    """The shared detectors (dpfdi, river, tolerance) and one optimal CUSUM per shift."""
    guess = threshold_for("mean", TARGET_RUN_LENGTH)  # log of the components' ARL0
    shared = [
        Detector("dpfdi MeanCusum", "log A", guess - 1.5, guess + 1.5, True, False,
                 lambda value: MeanCusum(math.exp(value))),
        Detector("PageHinkley", "threshold", 3.0, 30.0, True, False, river=page_hinkley),
        Detector("ADWIN", "delta", 1e-8, 0.1, False, True, river=adwin),
        Detector(f"tolerance (window {WINDOW})", "tol", 1.0, 1.5, True, False, MovingMeanTolerance),
    ]
    return shared, [oracle(shift) for shift in SHIFTS]


def cell(delay: Delay) -> str:
    return f"{delay.mean:8.2f} ±{delay.standard_error:5.2f}"


def print_tables(shared: Sequence[Tuned], delays: dict[str, list[Delay]]) -> None:
    """Print the delays, their ratios to the optimum, the trial counts and the verdict."""
    columns = ["optimal CUSUM", *[t.detector.name for t in shared]]
    short = ["optimal", "dpfdi", "PageHinkley", "ADWIN", "tolerance"]
    print(f"\nMean detection delay in samples (± standard error), ARL0 = {TARGET_RUN_LENGTH:g}")
    print(f"{'delta':>5} {'Siegmund':>9}" + "".join(f"{name:>16}" for name in short))
    for i, shift in enumerate(SHIFTS):
        row = "".join(f"{cell(delays[name][i]):>16}" for name in columns)
        print(f"{shift:5.1f} {siegmund_delay(shift):9.2f}{row}")

    print("\nRatio of the mean delay to the optimal CUSUM's")
    print(f"{'delta':>5} {'Siegmund':>9}" + "".join(f"{name:>12}" for name in short[1:]))
    for i, shift in enumerate(SHIFTS):
        best = delays[columns[0]][i].mean
        row = "".join(f"{delays[name][i].mean / best:12.3f}" for name in columns[1:])
        print(f"{shift:5.1f} {siegmund_delay(shift) / best:9.3f}{row}")

    print(f"\nTrials per delta: {TRIALS} (burn-in {BURN_IN}, cap {CAP}); discarded / missed:")
    print(f"{'delta':>5}" + "".join(f"{name:>16}" for name in short))
    for i, shift in enumerate(SHIFTS):
        row = "".join(
            f"{f'{delays[name][i].discarded} / {delays[name][i].missed}':>16}" for name in columns
        )
        print(f"{shift:5.1f}{row}")

    ratios = [
        (shift, delays[columns[1]][i].mean / delays[columns[0]][i].mean)
        for i, shift in enumerate(SHIFTS)
        if shift >= 1.0
    ]
    worst = max(ratio for _, ratio in ratios)
    verdict = "PASS" if worst <= RATIO_LIMIT else "FAIL"
    listed = ", ".join(f"δ={shift:g}: {ratio:.3f}" for shift, ratio in ratios)
    print(f"\n{verdict}: dpfdi delay / optimal CUSUM delay ≤ {RATIO_LIMIT} for all δ ≥ 1")
    print(f"      ratios {listed}; worst {worst:.3f}")


def print_tuning(tuned: Sequence[Tuned]) -> None:
    print(f"Tuning to ARL0 = {TARGET_RUN_LENGTH:g} samples (bisection on log ARL0, restart after")
    print("each false alarm); ARL0 on the tuning series and on a fresh one (± standard error):")
    print(
        f"{'detector':>24} {'parameter':>18} {'samples':>9} {'tuning ARL0':>21} {'check ARL0':>21}"
    )
    for t in tuned:
        parameter = f"{t.detector.parameter}={t.value:.4g}"
        fit = f"{t.run_length:7.0f} ±{t.run_length / math.sqrt(max(t.alarms, 1)):4.0f} ({t.alarms})"
        check = t.check_run_length / math.sqrt(max(t.check_alarms, 1))
        checked = f"{t.check_run_length:7.0f} ±{check:4.0f} ({t.check_alarms})"
        print(f"{t.detector.name:>24} {parameter:>18} {t.samples:9.0e} {fit:>21} {checked:>21}")


def main() -> None:
    start = time.perf_counter()
    shared_detectors, optimal_detectors = detectors()
    shared = [tune(d, SEED + 10 * k) for k, d in enumerate(shared_detectors)]
    optimal = [tune(d, SEED + 100 + 10 * k) for k, d in enumerate(optimal_detectors)]
    print_tuning([*optimal, *shared])
    print("(river: PageHinkley min_instances=10, delta=0.5, alpha=1, mode='both';")
    print(" ADWIN clock=1, max_buckets=5, min_window_length=5, grace_period=10; river resets")
    print(" itself on the update after a detection.)")

    noise = np.random.default_rng(SEED + 1000).standard_normal((TRIALS, BURN_IN + CAP))
    delays: dict[str, list[Delay]] = {"optimal CUSUM": []}
    for tuned in shared:
        delays[tuned.detector.name] = [detection_delay(tuned, s, noise) for s in SHIFTS]
    for tuned, shift in zip(optimal, SHIFTS, strict=True):
        delays["optimal CUSUM"].append(detection_delay(tuned, shift, noise))
    print_tables(shared, delays)
    print(f"\nRun time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
