"""Ordinary least squares with the parameter covariance, eqs. (8)–(10) of the paper."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["LeastSquaresFit", "fit_least_squares"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LeastSquaresFit:
    """Result of ``y = X·theta + e``.

    Attributes
    ----------
    theta : estimate (9), ``(XᵀX)⁻¹Xᵀy``.
    covariance : (10), ``s²·(XᵀX)⁻¹``.
    residual_variance : ``s² = |y - X·theta|² / (N - p)``.
    samples : N, the number of equations.
    """

    theta: FloatArray
    covariance: FloatArray
    residual_variance: float
    samples: int

    @property
    def standard_errors(self) -> FloatArray:
        """Standard error of each parameter."""
        return np.sqrt(np.diag(self.covariance))


def fit_least_squares(
    regressors: FloatArray,
    target: FloatArray,
    instruments: FloatArray | None = None,
    *,
    correlation_lags: int = 0,
) -> LeastSquaresFit:
    """Fit ``target ≈ regressors @ theta`` by least squares.

    Columns are scaled before solving so that the normal equations stay well
    conditioned when regressors differ by orders of magnitude.

    With ``instruments`` (same shape as ``regressors``: the same regressors built
    from independent, redundant measurements) the instrumental-variable form
    ``theta = (ZᵀX)⁻¹Zᵀy`` is used, with covariance ``s²(ZᵀX)⁻¹ZᵀZ(XᵀZ)⁻¹``. It
    removes the bias that noise in the regressors gives ordinary least squares.

    With ``correlation_lags > 0`` the residuals are taken as correlated up to that
    lag and heteroscedastic: the covariance is the Newey–West (Bartlett-weighted)
    sandwich instead of (10), which assumes white residuals.

    >>> x = np.column_stack([np.ones(50), np.arange(50.0)])
    >>> fit = fit_least_squares(x, 3.0 + 2.0 * np.arange(50.0))
    >>> np.round(fit.theta, 6).tolist()
    [3.0, 2.0]
    """
    x = np.asarray(regressors, dtype=float)
    y = np.asarray(target, dtype=float)
    samples, count = x.shape
    if samples <= count:
        raise ValueError(f"need more than {count} samples to fit {count} parameters")
    scale = np.linalg.norm(x, axis=0)
    if np.any(scale == 0):
        raise ValueError("a regressor is identically zero: the data do not excite the model")
    scaled = x / scale
    z = scaled if instruments is None else np.asarray(instruments, dtype=float) / scale
    cross = np.linalg.inv(z.T @ scaled)
    theta_scaled = cross @ (z.T @ y)
    residual = y - scaled @ theta_scaled
    variance = float(residual @ residual / (samples - count))
    if correlation_lags > 0:
        scores = z * residual[:, None]
        meat = scores.T @ scores
        for lag in range(1, correlation_lags + 1):
            weight = 1.0 - lag / (correlation_lags + 1.0)
            product = scores[lag:].T @ scores[:-lag]
            meat += weight * (product + product.T)
        meat *= samples / (samples - count)
    else:
        meat = variance * (z.T @ z)
    theta = theta_scaled / scale
    covariance = (cross @ meat @ cross.T) / np.outer(scale, scale)
    return LeastSquaresFit(theta, covariance, variance, samples)
