"""Window-limited generalised likelihood ratio test for a drift (eq. (2)).

A drift starting after sample ``s`` adds ``a·(t - s)`` to a white unit-variance
residual. Maximised over the unknown rate ``a``, the log-likelihood ratio is
``(sum_t (t - s)·e_t)² / (2·sum_t (t - s)²)``; the test takes its maximum over
the start ``s`` within the last ``window`` samples (Willsky & Jones; Lai).
"""

from __future__ import annotations

import copy
from bisect import bisect_right
from collections import deque
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.checks import count, positive
from dpfdi.detect.base import SequentialTest

__all__ = ["DEFAULT_DRIFT_WINDOW", "DriftGlr", "drift_lengths"]

FloatArray = NDArray[np.float64]

#: Longest drift history considered, in samples of the residual.
DEFAULT_DRIFT_WINDOW = 120

#: Shortest history: below it a drift is indistinguishable from a step.
MINIMUM_DRIFT_LENGTH = 4

#: Drift lengths examined: a geometric grid, dense enough that the maximum over the
#: start time loses little (consecutive lengths differ by at most about 20 %).
_GRID_POINTS = 18


@lru_cache(maxsize=32)
def drift_lengths(window: int) -> NDArray[np.int64]:
    """The candidate drift lengths, from :data:`MINIMUM_DRIFT_LENGTH` to ``window``
    (one read-only array per window: every test of that window shares it).

    >>> drift_lengths(10).tolist()
    [4, 5, 6, 7, 8, 9, 10]
    """
    grid = np.geomspace(MINIMUM_DRIFT_LENGTH, max(window, MINIMUM_DRIFT_LENGTH), _GRID_POINTS)
    lengths = np.unique(np.round(grid).astype(np.int64))
    lengths.setflags(write=False)
    return lengths


@lru_cache(maxsize=1)
def _drift_update() -> Any:
    """The compiled update (numba imported when a test first takes a value alone)."""
    from dpfdi.detect.compiled import drift_update

    return drift_update


class DriftGlr(SequentialTest):
    """GLR statistic for a linear drift of unknown rate and start.

    >>> test = DriftGlr(threshold=8.0)
    >>> [test.update(0.5 * (t + 1)) for t in range(9)][-1]
    True
    >>> round(test.rate, 2)
    0.5
    """

    name = "drift"

    def __init__(self, threshold: float, window: int = DEFAULT_DRIFT_WINDOW) -> None:
        self._threshold = positive("DriftGlr", "threshold", threshold, infinite=True)
        self.window = count("DriftGlr", "window", window, MINIMUM_DRIFT_LENGTH)
        self._history: deque[float] = deque(maxlen=self.window)
        self._lengths = drift_lengths(self.window)
        self._denominators = self._lengths * (self._lengths + 1) * (2 * self._lengths + 1) / 6.0
        self._positions = (self._lengths - 1).astype(np.int64)
        self._grid = self._lengths.tolist()
        self._twice = 2.0 * self._denominators
        #: ``N_l = Σ_(p<l) (l - p)·e_(T-p)`` for every length l = 1..window: a new value
        #: ``x`` gives ``N'_l = l·x + N_(l-1)``, so an update costs no sum over the window.
        self._numerators = np.zeros(self.window)
        self._steps = np.arange(1.0, self.window + 1.0)
        self._longest = int(self._lengths[-1])
        self._statistic = 0.0
        self.rate = 0.0
        self.length = 0

    @classmethod
    def for_run_length(cls, run_length: float, window: int = DEFAULT_DRIFT_WINDOW) -> DriftGlr:
        """The test whose false-alarm average run length is ``run_length`` samples."""
        from dpfdi.detect.thresholds import threshold_for

        return cls(threshold_for("drift", run_length), window)

    @property
    def threshold(self) -> float:
        return self._threshold

    @property
    def statistic(self) -> float:
        return self._statistic

    def update(self, value: float) -> bool:
        value = float(value)
        self._history.append(value)
        count = len(self._history)
        # For a start m samples back, the weights of e_T, e_(T-1), ... are m, m-1, ..., 1.
        usable = len(self._grid) if count >= self._longest else bisect_right(self._grid, count)
        self._statistic, best, self.rate = _drift_update()(
            self._numerators, self._steps, self._positions, self._twice, self._denominators,
            usable, value)
        if count < MINIMUM_DRIFT_LENGTH:
            self._statistic, self.rate, self.length = 0.0, 0.0, 0
            return False
        self.length = self._grid[best]
        return self._statistic >= self._threshold

    def _recount(self) -> None:
        """The numerators from the history (after a restore or a batch run)."""
        recent = np.asarray(self._history, dtype=float)[::-1]
        numerators = np.zeros(self.window)
        if len(recent):
            lengths = np.arange(1, len(recent) + 1)
            prefix = np.cumsum(recent)
            weighted = np.cumsum(np.arange(len(recent)) * recent)
            numerators[: len(recent)] = lengths * prefix - weighted
            # Lengths beyond the history: the samples before it count as zeros.
            numerators[len(recent) :] = numerators[len(recent) - 1] + prefix[-1] * (
                np.arange(len(recent) + 1, self.window + 1) - len(recent))
        self._numerators = numerators

    def copy(self) -> DriftGlr:
        twin = copy.copy(self)
        twin._history = deque(self._history, maxlen=self.window)
        twin._numerators = self._numerators.copy()
        return twin

    def get_state(self) -> dict[str, object]:
        return {"history": list(self._history), "statistic": self._statistic}

    def set_state(self, state: dict[str, object]) -> None:
        self._history = deque(state["history"], maxlen=self.window)  # type: ignore[call-overload]
        self._statistic = float(state["statistic"])  # type: ignore[arg-type]
        self._recount()

    def reset(self) -> None:
        self._history.clear()
        self._numerators = np.zeros(self.window)
        self._statistic = 0.0
        self.rate = 0.0
        self.length = 0

    def run(self, values: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=float)
        history = np.concatenate([np.asarray(self._history), x])
        offset = len(self._history)
        count = len(history)
        out = np.zeros(len(x))
        c0 = np.concatenate([[0.0], np.cumsum(history)])
        c1 = np.concatenate([[0.0], np.cumsum(np.arange(count) * history)])
        # The numerator of the end e with the start s = e + 1 - L, the sum over t in
        # [s, e] of (t - s + 1)·x_t, is F(e) + L·c0[e+1] - G(s), with
        # F(e) = c1[e+1] - e·c0[e+1] and G(j) = c1[j] - (j - 1)·c0[j]: per length, a slice
        # of each (the ends contiguous) rather than their sums gathered.
        after = c0[offset + 1 :]
        f = c1[offset + 1 :] - np.arange(offset, count) * after
        g = c1 - np.arange(-1, count) * c0
        for length, twice in zip(self._lengths.tolist(), self._twice.tolist(), strict=True):
            first = max(0, length - 1 - offset)
            if first >= len(x):
                break
            start = offset + first + 1 - length
            numerator = f[first:] + length * after[first:] - g[start : start + len(x) - first]
            np.maximum(out[first:], numerator * numerator / twice, out=out[first:])
        for value in x[-self.window :]:
            self._history.append(float(value))
        self._recount()
        if len(x):
            self._statistic = float(out[-1])
        return out
