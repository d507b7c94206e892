"""Sequential tests on one normalised residual: whiten, test, latch the first alarm."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.base import SequentialTest, first_alarm
from dpfdi.detect.block_noise import NoiseWeights
from dpfdi.detect.cusum import MeanCusum
from dpfdi.detect.decorrelate import Whitener
from dpfdi.detect.glr import DriftGlr
from dpfdi.detect.variance import VarianceCusum

__all__ = ["RESIDUAL_TESTS", "ResidualVerdict", "residual_tests", "test_residual"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: The tests every residual goes through, in reporting order.
RESIDUAL_TESTS = ("mean", "variance", "drift")


@dataclass(frozen=True)
class ResidualVerdict:
    """Outcome of the sequential tests on one residual.

    Attributes
    ----------
    alarm_index : raw sample index at which the first test alarmed (None: no alarm).
    test : name of that test.
    change_index : raw sample index where the change most likely began (Page's
        estimate: the last time the alarming statistic was at zero).
    ratios : per test, statistic / threshold at every raw sample (held between blocks).
    ready : raw samples at which the tests have seen at least one valid block.
    """

    alarm_index: int | None
    test: str | None
    change_index: int | None
    ratios: dict[str, FloatArray] = field(default_factory=dict)
    ready: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def consistent_at(self, index: int) -> bool:
        """False from the alarm on: the entry latches until the supervisor resets it."""
        return self.alarm_index is None or index < self.alarm_index


def residual_tests(whitener: Whitener, run_length: float) -> dict[str, SequentialTest]:
    """The mean, variance and drift tests of one residual, each set through ``whitener``
    for an ARL0 of ``run_length`` raw samples (allowing for its estimation error)."""
    factories: dict[str, Callable[[float], SequentialTest]] = {
        "mean": MeanCusum.for_run_length,
        "variance": VarianceCusum.for_run_length,
        "drift": DriftGlr.for_run_length,
    }
    return {name: factories[name](whitener.run_length(run_length, name))
            for name in RESIDUAL_TESTS}


def test_residual(
    normalised: FloatArray, valid: BoolArray, whitener: Whitener, run_length: float,
    weights: NoiseWeights | None = None,
) -> ResidualVerdict:
    """Run the mean, variance and drift tests on a residual of unit variance.

    ``run_length`` is each test's ARL0 in raw samples; the tests see one whitened
    value per block, so their thresholds use ``run_length / block``. ``weights``
    describe the residual's noise, for a whitener whose stage 1 needs them.
    """
    samples = len(normalised)
    ends, innovations = whitener.transform(normalised, valid, weights)
    usable = np.isfinite(innovations)
    clean = np.where(usable, innovations, 0.0)
    tests = residual_tests(whitener, run_length)
    alarm_block: int | None = None
    alarm_test: str | None = None
    statistics: dict[str, FloatArray] = {}
    for name, test in tests.items():
        statistic = np.where(usable, test.run(clean), 0.0)
        statistics[name] = statistic
        index = first_alarm(statistic, test.threshold)
        if index is not None and (alarm_block is None or index < alarm_block):
            alarm_block, alarm_test = index, name
    grid = _grid(ends, samples)
    ratios = {
        name: _hold(grid, statistics[name] / tests[name].threshold, samples)
        for name in RESIDUAL_TESTS
    }
    ready = _hold(grid, (np.cumsum(usable) > 0).astype(float), samples) > 0.5
    if alarm_block is None or alarm_test is None:
        return ResidualVerdict(None, None, None, ratios, ready)
    change_block = _change_block(statistics[alarm_test], alarm_block, alarm_test, clean)
    change_index = max(int(ends[max(change_block, 0)]) - whitener.block + 1, 0)
    return ResidualVerdict(int(ends[alarm_block]), alarm_test, change_index, ratios, ready)


def _change_block(statistic: FloatArray, alarm: int, name: str, values: FloatArray) -> int:
    """Block where the change began: Page's last zero for a CUSUM, the drift's start for GLR."""
    if name == "drift":
        test = DriftGlr(threshold=np.inf)
        for value in values[max(0, alarm - test.window + 1) : alarm + 1]:
            test.update(float(value))
        return alarm - test.length + 1
    zeros = np.flatnonzero(statistic[: alarm + 1] <= 0.0)
    return int(zeros[-1]) + 1 if zeros.size else 0


def _grid(ends: NDArray[np.int64], samples: int) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """For each raw sample, the last block ended at or before it, and whether there is one."""
    if len(ends) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(samples, dtype=bool)
    positions = np.searchsorted(ends, np.arange(samples), side="right") - 1
    known = positions >= 0
    return positions[known], known


def _hold(
    grid: tuple[NDArray[np.int64], NDArray[np.bool_]], values: FloatArray, samples: int
) -> FloatArray:
    """Spread block values onto the raw grid (:func:`_grid`): each holds from its block's
    end to the next."""
    positions, known = grid
    out = np.zeros(samples, dtype=float)
    if positions.size:
        out[known] = np.asarray(values, dtype=float)[positions]
    return out
