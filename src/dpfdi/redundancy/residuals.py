"""Residuals between pairs of groups and their predicted spread.

A pair's residual is the difference of two groups' functions: it belongs with the
functions, and identification (which calibrates each pair) and the tests read it here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import NoiseWeights
from dpfdi.redundancy.fitted import FittedModel
from dpfdi.redundancy.groups import GroupOutputs

__all__ = ["normalised_pair", "pair_residuals", "twin_spread"]

FloatArray = NDArray[np.float64]


def pair_residuals(
    outputs: GroupOutputs, first: int, second: int
) -> tuple[FloatArray, FloatArray]:
    """Residual ``MV_first - MV_second`` and the variance the instruments' noise gives it
    at each sample (the parameters' error is the whitener's parameter filter's)."""
    residual = outputs.values[first] - outputs.values[second]
    noise_variance = outputs.shared_variances.get(
        (first, second), outputs.variances[first] + outputs.variances[second]
    )
    # Per window of a batch (time along the last axis), as each is evaluated alone.
    floor = 1e-12 * np.maximum(noise_variance.max(axis=-1, keepdims=True), 1.0)
    return residual, np.maximum(noise_variance, floor)


def normalised_pair(
    outputs: GroupOutputs, model: FittedModel, first: int, second: int, scale: float
) -> tuple[FloatArray, NoiseWeights | None]:
    """The residual over ``scale`` times its predicted noise spread, and its noise weights
    for the whitener (None when a function cannot give its sensitivities)."""
    residual, noise_variance = pair_residuals(outputs, first, second)
    normaliser = 1.0 / (scale * np.sqrt(noise_variance))
    weights = outputs.noise_weights(first, second, normaliser, model.smoother, model.covariance)
    return residual * normaliser, weights


def twin_spread(noise: Mapping[str, float], device: str, twin: str) -> float:
    """Standard deviation of ``device - twin`` from their noise: the one normaliser of a
    twin comparison, batch and on line (never zero, so a noise-free pair stays finite).

    >>> twin_spread({"n": 0.003, "n_r": 0.004}, "n", "n_r")
    0.005
    """
    return max(math.hypot(noise[device], noise[twin]), 1e-12)
