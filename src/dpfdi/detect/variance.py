"""One-sided CUSUM for an increase of the variance (precision degradation, eq. (3)).

For a white residual ``e ~ N(0, 1)`` that may become ``N(0, lambda)``, the
log-likelihood ratio of one sample is ``(1 - 1/lambda)/2·e² - ln(lambda)/2``;
divided by ``(1 - 1/lambda)/2`` the CUSUM reads ``V = max(0, V + e² - c)`` with
``c = ln(lambda)/(1 - 1/lambda)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dpfdi.checks import above, positive
from dpfdi.detect.base import SequentialTest
from dpfdi.detect.cusum import one_sided_cusum

__all__ = ["DESIGN_VARIANCE_RATIO", "VarianceCusum"]

FloatArray = NDArray[np.float64]

#: Variance ratio the test is tuned for (the standard deviation grows by about 1.7).
DESIGN_VARIANCE_RATIO = 3.0


class VarianceCusum(SequentialTest):
    """CUSUM of ``e² - c`` for a variance increase.

    >>> test = VarianceCusum(threshold=10.0)
    >>> any(test.update(v) for v in [2.0] * 3)
    False
    >>> any(test.update(v) for v in [2.0] * 2)
    True
    """

    name = "variance"

    def __init__(self, threshold: float, ratio: float = DESIGN_VARIANCE_RATIO) -> None:
        above("VarianceCusum", "ratio", ratio, 1.0)
        self._threshold = positive("VarianceCusum", "threshold", threshold, infinite=True)
        self.reference = math.log(ratio) / (1.0 - 1.0 / ratio)
        self._state = 0.0

    @classmethod
    def for_run_length(cls, run_length: float) -> VarianceCusum:
        """The test whose false-alarm average run length is ``run_length`` samples."""
        from dpfdi.detect.thresholds import threshold_for

        return cls(threshold_for("variance", run_length))

    @property
    def threshold(self) -> float:
        return self._threshold

    @property
    def statistic(self) -> float:
        return self._state

    def update(self, value: float) -> bool:
        self._state = max(0.0, self._state + value * value - self.reference)
        return self._state >= self._threshold

    def reset(self) -> None:
        self._state = 0.0

    def get_state(self) -> dict[str, object]:
        return {"state": self._state}

    def set_state(self, state: dict[str, object]) -> None:
        self._state = float(state["state"])  # type: ignore[arg-type]

    def run(self, values: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=float)
        out = one_sided_cusum(x**2, self.reference, self._state)
        if len(out):
            self._state = float(out[-1])
        return out
