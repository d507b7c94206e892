"""Residuals between pairs of groups and their predicted spread."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dpfdi.redundancy.groups import GroupOutputs

if TYPE_CHECKING:
    from dpfdi.identify.model import IdentifiedModel

__all__ = ["pair_residuals"]

FloatArray = NDArray[np.float64]


def pair_residuals(
    outputs: GroupOutputs, model: IdentifiedModel, first: int, second: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Residual ``MV_first - MV_second`` with its predicted variances.

    Returns ``(residual, noise_variance, parameter_variance)``: the variance the
    instruments' noise gives the residual at each sample, and the variance the
    parameter covariance (10) gives it at the current operating point
    (``dᵀ·V·d`` with ``d`` the residual's gradient with respect to the parameters).
    """
    residual = outputs.values[first] - outputs.values[second]
    noise_variance = outputs.shared_variances.get(
        (first, second), outputs.variances[first] + outputs.variances[second]
    )
    floor = 1e-12 * max(float(np.max(noise_variance)), 1.0)
    gradient = outputs.gradients[first] - outputs.gradients[second]
    parameter_variance = np.einsum("tp,pq,tq->t", gradient, model.covariance, gradient)
    return residual, np.maximum(noise_variance, floor), np.maximum(parameter_variance, 0.0)
