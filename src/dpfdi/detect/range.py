"""Range check: a reading outside the instrument's valid range is a fault of that sensor."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.base import SequentialTest
from dpfdi.errors import ParameterError

__all__ = ["RangeCheck"]

FloatArray = NDArray[np.float64]


class RangeCheck(SequentialTest):
    """Alarm on any reading outside ``[low, high]`` (or not finite).

    >>> check = RangeCheck(-10.0, 10.0)
    >>> [check.update(v) for v in (0.0, 12.0)]
    [False, True]
    """

    name = "range"

    def __init__(self, low: float = -math.inf, high: float = math.inf) -> None:
        self.low, self.high = float(low), float(high)
        if not self.low < self.high:  # also refuses NaN
            raise ParameterError(f"RangeCheck: low {low!r}, high {high!r}: expected low < high")
        self._excess = 0.0

    @property
    def threshold(self) -> float:
        return 1.0

    @property
    def statistic(self) -> float:
        """1 when the last reading lay outside the range, else 0."""
        return 1.0 if self._excess > 0.0 else 0.0

    @property
    def excess(self) -> float:
        """How far the last reading lay outside the range (0 inside)."""
        return self._excess

    def update(self, value: float) -> bool:
        if self.low <= value <= self.high:  # the usual case, first (NaN is not inside)
            self._excess = 0.0
            return False
        if not math.isfinite(value):
            self._excess = math.inf
        else:
            self._excess = max(value - self.high, self.low - value, 0.0)
        return self._excess > 0.0

    def reset(self) -> None:
        self._excess = 0.0

    def get_state(self) -> dict[str, object]:
        return {"excess": self._excess}

    def set_state(self, state: dict[str, object]) -> None:
        self._excess = float(state["excess"])  # type: ignore[arg-type]

    def run(self, values: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=float)
        excess = np.maximum(np.maximum(x - self.high, self.low - x), 0.0)
        excess = np.where(np.isfinite(x), excess, np.inf)
        if len(x):
            self._excess = float(excess[-1])
        return (excess > 0.0).astype(float)
