"""Thresholds from target false-alarm average run lengths, calibrated by simulation.

For each test the average run length under no fault (ARL0) is measured on white
Gaussian noise for a grid of thresholds (for the parallel CUSUM: of the log of
its components' ARL0) — restarting the test from zero after
each alarm, so that ``ARL0 = samples / alarms`` — and ``log ARL0`` is fitted as a
straight line in the threshold over the grid's upper part, where the theory of
CUSUM-type tests says it is asymptotically linear (Siegmund). The table ships
with the package (``calibration.json``) and is read by
:mod:`dpfdi.detect.thresholds`; ``python -m dpfdi.detect.calibration`` measures it
again. ``benchmarks/false_alarms.py`` checks the thresholds on
simulated plant residuals against measurable targets.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dpfdi.detect.base import SequentialTest, first_alarm
from dpfdi.detect.thresholds import (
    SIEGMUND_OVERSHOOT,
    extrapolated_threshold,
    siegmund_log_run_length,
    tabulated_curve,
    threshold_for,
)

__all__ = ["SIEGMUND_OVERSHOOT", "TESTS", "calibrate", "extrapolated_threshold",
           "measure_run_length", "siegmund_log_run_length", "tabulated_curve", "threshold_for"]

TestFactory = Callable[[float], SequentialTest]


def _mean(parameter: float) -> SequentialTest:
    """The parallel CUSUM whose one-sided components each have ARL0 ``exp(parameter)``."""
    from dpfdi.detect.cusum import MeanCusum

    return MeanCusum(math.exp(parameter))


def _variance(threshold: float) -> SequentialTest:
    from dpfdi.detect.variance import VarianceCusum

    return VarianceCusum(threshold)


def _drift(threshold: float) -> SequentialTest:
    from dpfdi.detect.glr import DriftGlr

    return DriftGlr(threshold)


#: The calibrated tests, their factories and the threshold grids measured.
TESTS: dict[str, tuple[TestFactory, Sequence[float]]] = {
    "mean": (_mean, (7.0, 8.5, 10.0, 11.5, 13.0, 14.5)),
    "variance": (_variance, (12.0, 16.0, 20.0, 24.0, 28.0, 32.0)),
    "drift": (_drift, (7.0, 8.0, 9.0, 10.0, 11.0, 12.0)),
}


def measure_run_length(
    factory: TestFactory, threshold: float, samples: int, seed: int = 0
) -> tuple[float, int]:
    """Empirical ARL0 of a test on ``samples`` white N(0, 1) values: ``(arl, alarms)``.

    >>> arl, alarms = measure_run_length(_mean, 7.0, 200_000, seed=1)
    >>> 150 < arl < 400
    True
    """
    rng = np.random.default_rng(seed)
    values = rng.standard_normal(samples)
    position = 0
    alarms = 0
    chunk = 4096
    test = factory(threshold)
    while position < samples:
        piece = values[position : position + chunk]
        statistic = test.run(piece)
        index = first_alarm(statistic, test.threshold)
        if index is None:
            position += len(piece)
            chunk = min(chunk * 2, 1 << 22)
            continue
        alarms += 1
        position += index + 1
        test.reset()
    return samples / max(alarms, 1), alarms


def calibrate(
    samples: int = 20_000_000, seed: int = 2024, only: Sequence[str] = ()
) -> dict[str, Any]:
    """Measure the tests' ARL0 on their threshold grids and fit ``log ARL0 = a + b·h``."""
    table: dict[str, Any] = {}
    for offset, (name, (factory, grid)) in enumerate(TESTS.items()):
        if only and name not in only:
            continue
        points = []
        for k, threshold in enumerate(grid):
            arl, alarms = measure_run_length(factory, threshold, samples, seed + 100 * offset + k)
            points.append([threshold, arl, alarms])
            line = f"{name:>9} h={threshold:5.2f} ARL0={arl:10.1f} ({alarms} alarms)"
            print(line, file=sys.stderr)
        usable = [p for p in points if p[2] >= 30]
        upper = usable[len(usable) // 2 - 1 :] if len(usable) >= 3 else usable
        h = np.array([p[0] for p in upper])
        log_arl = np.log([p[1] for p in upper])
        weights = np.sqrt([p[2] for p in upper])
        slope, intercept = np.polyfit(h, log_arl, 1, w=weights)
        table[name] = {"points": points, "intercept": float(intercept), "slope": float(slope)}
    return table


def curves() -> dict[str, Any]:
    """Brook–Evans curves of the parallel CUSUM's design references, for the shipped table."""
    from dpfdi.detect.cusum import DESIGN_SHIFTS, run_length_curve

    out = {}
    for shift in DESIGN_SHIFTS:
        h, log_arl = run_length_curve(shift / 2.0)
        out[f"{shift / 2.0:g}"] = {"h": h.tolist(), "log_arl": log_arl.tolist()}
    return out


def main() -> None:
    """Measure the table again (all tests, or those named) and update the shipped file."""
    target = Path(__file__).with_name("calibration.json")
    only = [name for name in sys.argv[1:] if name != "curves"]
    unknown = [name for name in only if name not in TESTS]
    if unknown:
        sys.exit(f"unknown test {unknown[0]!r}; expected some of {', '.join(TESTS)}, or curves")
    table = json.loads(target.read_text("utf-8")) if target.exists() else {}
    if "curves" in sys.argv[1:] or not sys.argv[1:]:
        table["curves"] = curves()
    if only or not sys.argv[1:]:
        table.update(calibrate(only=only))
    target.write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {target}", file=sys.stderr)


if __name__ == "__main__":
    main()
