"""The rule-base matrix of pairwise consistency checks (Tables I and II).

Entry (i, j) is 1 when groups i and j agree over the sliding window, 0 when the
window test rejects their equality. The diagonal is 1. The matrix is evaluated
at every sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.tolerance import WindowTest
from dpfdi.redundancy.groups import GroupOutputs
from dpfdi.rules.residuals import pair_residuals

if TYPE_CHECKING:
    from dpfdi.identify.model import IdentifiedModel

__all__ = ["MatrixTrace", "consistency_matrices"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MatrixTrace:
    """The rule matrix over time.

    Attributes
    ----------
    names : group names in matrix order.
    time : sample times [s].
    matrix : (samples, groups, groups) array of 0/1.
    ready : samples at which every entry has a full window.
    mean_statistic, variance_statistic : (samples, groups, groups) test statistics
        relative to their thresholds.
    """

    names: tuple[str, ...]
    time: FloatArray
    matrix: NDArray[np.int8]
    ready: NDArray[np.bool_]
    mean_statistic: FloatArray
    variance_statistic: FloatArray

    def at(self, index: int) -> list[list[int]]:
        """The matrix at one sample as nested lists."""
        return self.matrix[index].astype(int).tolist()


def consistency_matrices(
    outputs: GroupOutputs, model: IdentifiedModel, test: WindowTest | None = None
) -> MatrixTrace:
    """Evaluate every pairwise check and assemble the matrix at each sample."""
    test = test or WindowTest()
    groups = len(outputs.names)
    samples = len(outputs.time)
    matrix = np.ones((samples, groups, groups), dtype=np.int8)
    mean_statistic = np.zeros((samples, groups, groups))
    variance_statistic = np.zeros((samples, groups, groups))
    ready = np.ones(samples, dtype=bool)
    for i, j in combinations(range(groups), 2):
        residual, noise_variance, parameter_variance = pair_residuals(outputs, model, i, j)
        calibration = model.pair(outputs.names[i], outputs.names[j])
        spread = calibration.scale * np.sqrt(noise_variance)
        verdict = test.evaluate(
            residual / spread,
            model.sample_rate,
            correlation_time=calibration.correlation_time,
            bias_variance=parameter_variance / spread**2,
            valid=outputs.valid,
        )
        for a, b in ((i, j), (j, i)):
            matrix[:, a, b] = verdict.consistent
            mean_statistic[:, a, b] = verdict.mean_statistic
            variance_statistic[:, a, b] = verdict.variance_statistic
        ready &= verdict.ready
    return MatrixTrace(
        outputs.names, outputs.time, matrix, ready, mean_statistic, variance_statistic
    )
