"""Type and size of an isolated sensor fault, from its difference with the healthy twin.

With the twin healthy, ``y = x_faulty - x_twin`` is the fault plus white noise of
known variance ``s² = sigma_faulty² + sigma_twin²``. From the estimated start
``t_f`` each fault model of the paper is fitted to ``y``:

=========  =============================  =====================
type       model of y after t_f            parameters
=========  =============================  =====================
bias       b + e                    (1)    b
drift      a·(t - t_f) + e          (2)    a
precision  e', var s² + sigma²      (3)    sigma
gain       (c - 1)·x̄_twin + e"      (4)    c
stuck      x_faulty = v (no noise)         v
=========  =============================  =====================

(``x̄_twin``: the twin averaged over ``GAIN_WINDOW`` samples, so that its noise does
not enter with the regressor; ``e" = c·e_f - e_t``: a gain scales the faulty
reading's noise too.) The type with the lowest Bayesian information criterion wins
(of those within ``BIC_MARGIN`` of it, the simplest); each parameter comes with a
95 % confidence interval. A stuck reading is recognised first, by
its spread falling far below the instrument's noise.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.quantiles import chi_square_upper_quantile
from dpfdi.enums import FaultKind, member

__all__ = ["FaultEstimate", "identify_fault"]

FloatArray = NDArray[np.float64]

#: The two-sided 95 % normal quantile, ``-scipy.special.ndtri(0.025)`` (scipy is not
#: imported: its start-up costs more than a diagnosis).
_Z95 = 1.9599639845400545


def _moving_mean(values: FloatArray, size: int) -> FloatArray:
    """Mean over ``size`` samples around each, the ends repeated (``scipy.ndimage``'s
    ``uniform_filter1d`` with ``mode="nearest"``, without its import time)."""
    left = size // 2
    padded = np.concatenate([np.full(left, values[0]), values,
                             np.full(size - 1 - left, values[-1])])
    return np.convolve(padded, np.full(size, 1.0 / size), mode="valid")

#: Types whose BIC is within this of the lowest are not told apart by the data (a bias
#: and a gain at a steady operating point): the first of PREFERENCE among them is chosen.
BIC_MARGIN = 2.0
PREFERENCE = ("bias", "drift", "gain", "precision")

#: Samples the twin is averaged over as the gain's regressor (1.1 s at 10 Hz).
GAIN_WINDOW = 11


@dataclass(frozen=True)
class FaultEstimate:
    """The identified fault: type, start and parameters with 95 % intervals."""

    kind: str
    since: float
    parameters: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    criteria: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, FaultKind):
            object.__setattr__(self, "kind", member(FaultKind, self.kind, "FaultEstimate.kind"))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready: ``{"name": {"value": v, "low": lo, "high": hi}}`` per parameter."""
        return {
            name: {"value": value, "low": low, "high": high}
            for name, (value, low, high) in self.parameters.items()
        }

    def describe(self, device: str, unit: str = "") -> str:
        """One line a DP engineer reads, e.g. ``ia_r: bias +200 A (±0.6 A), since t = 120.0 s``.

        >>> FaultEstimate("bias", 61.2, {"size": (52.0, 49.0, 55.0)}).describe("ia_r", "A")
        'ia_r: bias +52 A (±3 A), since t = 61.2 s'
        """
        u = f" {unit}" if unit else ""
        value, low, high = next(iter(self.parameters.values()), (0.0, 0.0, 0.0))
        half = (high - low) / 2.0
        if self.kind == "stuck":
            detail = f"stuck at {value:.5g}{u}"
        elif self.kind == "gain":
            detail = f"gain ×{value:.4g} (±{half:.2g})"
        elif self.kind == "drift":
            rate = f"{u}/s" if unit else "/s"
            detail = f"drift {value:+.3g}{rate} (±{half:.2g}{rate})"
        elif self.kind == "precision":
            detail = f"precision loss, extra noise σ {value:.3g}{u} (±{half:.2g}{u})"
        else:
            detail = f"{self.kind} {value:+.4g}{u} (±{half:.2g}{u})"
        return f"{device}: {detail}, since t = {self.since:.1f} s"


def identify_fault(
    time: FloatArray,
    faulty: FloatArray,
    twin: FloatArray,
    noise_faulty: float,
    noise_twin: float,
    start_index: int,
    *,
    search: float = 60.0,
    frozen_index: int | None = None,
    detected_index: int | None = None,
) -> FaultEstimate:
    """Fit every fault type to the record and pick the best by BIC.

    The start ``t_f`` of each type is searched from ``search`` seconds before
    ``start_index`` (the detectors' estimate) to a little after the detection
    (``detected_index``), by maximum likelihood: before ``t_f`` the difference is
    noise only. A device that froze
    (``frozen_index``: where its freeze test alarmed) is stuck from its first
    repeated reading.

    >>> t = np.arange(0.0, 100.0, 0.1)
    >>> rng = np.random.default_rng(0)
    >>> truth = 1000.0 + 50.0 * np.sin(t / 5.0)
    >>> twin = truth + rng.normal(0, 10.0, t.size)
    >>> faulty = truth + rng.normal(0, 10.0, t.size) + np.where(t >= 40.0, 60.0, 0.0)
    >>> estimate = identify_fault(t, faulty, twin, 10.0, 10.0, 430)
    >>> estimate.kind, round(estimate.parameters["size"][0]), estimate.since
    ('bias', 60, 40.0)
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(faulty, dtype=float)
    y = x - np.asarray(twin, dtype=float)
    reference = _moving_mean(np.asarray(twin, dtype=float), GAIN_WINDOW)
    variance = noise_faulty**2 + noise_twin**2
    rate = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    if frozen_index is not None:
        repeats = np.flatnonzero(np.diff(x[: frozen_index + 1]) != 0.0)
        first = int(repeats[-1]) + 1 if repeats.size else 0
        value = float(x[first])
        return FaultEstimate("stuck", float(t[first]), {"value": (value, value, value)})
    low = max(int(start_index - search * rate), 0)
    latest = max(start_index, detected_index if detected_index is not None else start_index)
    high = min(int(latest + 0.1 * search * rate), len(t) - 10)
    step = max(1, (high - low) // 600)
    candidates = np.arange(low, max(high, low) + 1, step)
    best: dict[str, tuple[float, int, dict[str, tuple[float, float, float]]]] = {}

    finite = bool(np.isfinite(y).all() and np.isfinite(reference).all())

    def scan(starts: Iterable[int], kinds: Collection[str] | None = None) -> None:
        starts = np.fromiter(starts, dtype=int)
        if not finite:  # the sums below need finite values; one fit per start then
            _scan_each(starts, kinds)
            return
        totals = _scan_totals(t, y, reference, low, starts, noise_faulty, noise_twin)
        for kind, values in totals.items():
            if starts.size == 0 or (kinds is not None and kind not in kinds):
                continue
            position = int(np.argmax(values))
            if not np.isfinite(values[position]):
                continue
            start = int(starts[position])
            # The winner's figures come from the direct fit, as each start's once did.
            total, parameters = _fit_at(start, (kind,))[kind]
            if kind not in best or total > best[kind][0]:
                best[kind] = (total, start, parameters)

    def _fit_at(
        start: int, only: Collection[str] | None = None
    ) -> dict[str, tuple[float, dict[str, tuple[float, float, float]]]]:
        before = y[low:start]
        quiet = _gaussian(before, variance) if before.size else 0.0
        fits = _fits(t[start:], y[start:], reference[start:], noise_faulty, noise_twin, only)
        return {kind: (quiet + value, parameters) for kind, (value, parameters) in fits.items()}

    def _scan_each(starts: Iterable[int], kinds: Collection[str] | None) -> None:
        for start in starts:
            for kind, (total, parameters) in _fit_at(int(start)).items():
                if kinds is not None and kind not in kinds:
                    continue
                if kind not in best or total > best[kind][0]:
                    best[kind] = (total, int(start), parameters)

    scan(candidates)
    if step > 1:
        # The coarse grid can miss the onset by a sample, and a step's one misplaced
        # reading then costs a bias more than a little extra noise costs a precision fault.
        for kind, (_, onset, _) in list(best.items()):
            near = range(max(onset - step + 1, low), min(onset + step, max(high, low) + 1))
            scan((k for k in near if k != onset), (kind,))
    n = len(y) - low
    count = {"bias": 2, "drift": 3, "gain": 2, "precision": 3}
    criteria = {k: -2.0 * v[0] + count[k] * math.log(n) for k, v in best.items()}
    lowest = min(criteria.values())
    kind = next(k for k in PREFERENCE if k in criteria and criteria[k] <= lowest + BIC_MARGIN)
    _, onset, parameters = best[kind]
    return FaultEstimate(kind, float(t[onset]), parameters, criteria)


def _scan_totals(
    t: FloatArray, y: FloatArray, reference: FloatArray, low: int, starts: NDArray[np.int_],
    noise_faulty: float, noise_twin: float,
) -> dict[str, FloatArray]:
    """Log-likelihood of the record under each type for every start at once.

    The quiet part before a start and each fit after it from prefix sums: the same
    likelihoods :func:`_fits` gives one start at a time, to rounding, in one pass;
    ``-inf`` where a type cannot be fitted."""
    variance = noise_faulty**2 + noise_twin**2
    log_two_pi = math.log(2 * math.pi)

    def suffix(values: FloatArray) -> FloatArray:
        prefix = np.concatenate([[0.0], np.cumsum(values)])
        return prefix[-1] - prefix[starts]

    centred = t - t[len(t) // 2]  # a straight line's fit is the same about any origin
    n = (len(y) - starts).astype(float)
    sum_y, sum_yy = suffix(y), suffix(y * y)
    with np.errstate(divide="ignore", invalid="ignore"):
        spread_bias = np.maximum(sum_yy - sum_y * sum_y / n, 0.0)
        quiet_squares = np.concatenate([[0.0], np.cumsum(y[low:] ** 2)])[starts - low]
        quiet = -0.5 * ((starts - low) * math.log(2 * math.pi * variance)
                        + quiet_squares / variance)

        def gaussian(squares: FloatArray, spread: FloatArray | float) -> FloatArray:
            return quiet - 0.5 * (n * (log_two_pi + np.log(spread)) + squares / spread)

        totals = {"bias": gaussian(spread_bias, variance)}
        sum_t, sum_tt, sum_ty = suffix(centred), suffix(centred**2), suffix(centred * y)
        sxx = sum_tt - sum_t * sum_t / n
        sxy = sum_ty - sum_t * sum_y / n
        drift = gaussian(np.maximum(spread_bias - sxy * sxy / sxx, 0.0), variance)
        totals["drift"] = np.where((n > 2) & (sxx > 0), drift, -np.inf)
        sum_ry, sum_rr = suffix(reference * y), suffix(reference * reference)
        slope = sum_ry / sum_rr
        gain = gaussian(np.maximum(sum_yy - slope * sum_ry, 0.0),
                        ((1.0 + slope) * noise_faulty) ** 2 + noise_twin**2)
        totals["gain"] = np.where(sum_rr > 0, gain, -np.inf)
        total = np.maximum(spread_bias / n, variance)
        totals["precision"] = np.where(n > 2, gaussian(spread_bias, total), -np.inf)
    return totals


def _gaussian(residual: FloatArray, variance: float) -> float:
    n = residual.size
    return float(-0.5 * (n * math.log(2 * math.pi * variance) + residual @ residual / variance))


def _fits(
    t: FloatArray, y: FloatArray, reference: FloatArray, noise_faulty: float, noise_twin: float,
    only: Collection[str] | None = None,
) -> dict[str, tuple[float, dict[str, tuple[float, float, float]]]]:
    """Log-likelihood and parameters (value, 95 % low, high) of each type after the start
    (of the types ``only`` names; the bias always: the others' likelihoods need its mean).

    Gain: ``y - (c - 1)·x̄_twin ≈ c·e_f - e_t``, variance ``c²·s_f² + s_t²``."""

    def wanted(kind: str) -> bool:
        return only is None or kind in only

    variance = noise_faulty**2 + noise_twin**2
    n = len(y)
    fits: dict[str, tuple[float, dict[str, tuple[float, float, float]]]] = {}
    bias = float(np.mean(y))
    half = _Z95 * math.sqrt(variance / n)
    fits["bias"] = (_gaussian(y - bias, variance), {"size": (bias, bias - half, bias + half)})
    elapsed = t - t[0]
    if wanted("drift") and n > 2 and np.ptp(elapsed) > 0:
        # y = alpha + a·(t - t0): the free intercept carries the uncertainty of the start.
        design = np.column_stack([np.ones(n), elapsed])
        information = np.linalg.inv(design.T @ design)
        alpha, rate = information @ (design.T @ y)
        half = _Z95 * math.sqrt(variance * information[1, 1])
        fits["drift"] = (
            _gaussian(y - alpha - rate * elapsed, variance),
            {"rate": (float(rate), float(rate - half), float(rate + half))},
        )
    if wanted("gain") and reference @ reference > 0:
        slope = float(reference @ y / (reference @ reference))
        half = _Z95 * math.sqrt(variance / (reference @ reference))
        factor = 1.0 + slope
        fits["gain"] = (
            _gaussian(y - slope * reference, (factor * noise_faulty) ** 2 + noise_twin**2),
            {"factor": (factor, factor - half, factor + half)},
        )
    if wanted("precision") and n > 2:
        spread = float(np.mean((y - bias) ** 2))
        total = max(spread, variance)
        low_total = (n - 1) * spread / chi_square_upper_quantile(n - 1, 0.025)
        high_total = (n - 1) * spread / chi_square_upper_quantile(n - 1, 0.975)
        fits["precision"] = (
            _gaussian(y - bias, total),
            {
                "sigma": (
                    math.sqrt(max(spread - variance, 0.0)),
                    math.sqrt(max(low_total - variance, 0.0)),
                    math.sqrt(max(high_total - variance, 0.0)),
                )
            },
        )
    return fits
