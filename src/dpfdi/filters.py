"""Noise-robust smoothing and differentiation by a Gaussian kernel.

The same kernel ``g`` smooths every signal and its exact derivative ``g'``
differentiates, so that a linear-in-parameters relation between signals and
their derivatives still holds, exactly, between the filtered signals:
``g * (dx/dt) = g' * x``. Raw finite differences of a noisy speed reading
would multiply its noise by ``1/dt``; the kernel derivative keeps it small.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import NDArray

from dpfdi.checks import positive

__all__ = ["GaussianSmoother"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GaussianSmoother:
    """Centred Gaussian smoothing and derivative kernels.

    Parameters
    ----------
    width : float
        Standard deviation of the kernel [s].
    sample_rate : float
        Samples per second of the signals to filter.
    reach : float
        Half-length of the kernel in standard deviations.

    Examples
    --------
    >>> s = GaussianSmoother(width=0.3, sample_rate=10.0)
    >>> t = np.arange(0, 10, 0.1)
    >>> d = s.derivative(t**2)
    >>> bool(np.allclose(d[s.margin:-s.margin], 2 * t[s.margin:-s.margin], atol=1e-3))
    True
    """

    width: float = 0.3
    sample_rate: float = 10.0
    reach: float = 3.5

    def __post_init__(self) -> None:
        for name in ("width", "sample_rate", "reach"):
            object.__setattr__(self, name, positive("GaussianSmoother", name, getattr(self, name)))

    @cached_property
    def _offsets(self) -> FloatArray:
        half = int(np.ceil(self.reach * self.width * self.sample_rate))
        return np.arange(-half, half + 1) / self.sample_rate

    @cached_property
    def smoothing_kernel(self) -> FloatArray:
        """Weights summing to one."""
        weights = np.exp(-0.5 * (self._offsets / self.width) ** 2)
        return weights / weights.sum()

    @cached_property
    def derivative_kernel(self) -> FloatArray:
        """Weights of the derivative, normalised so that a ramp of slope 1 gives 1."""
        tau = self._offsets
        weights = tau * np.exp(-0.5 * (tau / self.width) ** 2)
        return weights / np.sum(weights * tau)

    @property
    def margin(self) -> int:
        """Samples at each end whose filtered value is not valid (the kernel's half-length)."""
        return len(self._offsets) // 2

    @property
    def smoothing_gain(self) -> float:
        """Variance of the smoothed white noise per unit input variance (sum of g²)."""
        return float(np.sum(self.smoothing_kernel**2))

    @property
    def derivative_gain(self) -> float:
        """Variance of the derivative of white noise per unit input variance (sum of g'²)."""
        return float(np.sum(self.derivative_kernel**2))

    def propagate(
        self, smooth_weight: FloatArray, derivative_weight: FloatArray | None = None
    ) -> FloatArray:
        """Variance factor of ``g*(a·e) + g'*(b·e)`` for unit white noise ``e``.

        ``a`` (``smooth_weight``) and ``b`` (``derivative_weight``) are per-sample
        sensitivities; the result at t is ``sum_k (g_k·a_(t+k) + g'_k·b_(t+k))²``.
        """
        a = np.asarray(smooth_weight, dtype=float)
        g = self.smoothing_kernel
        total = self._convolve(a**2, g**2)
        if derivative_weight is not None:
            b = np.asarray(derivative_weight, dtype=float)
            w = self.derivative_kernel
            total += 2.0 * self._convolve(a * b, g * w) + self._convolve(b**2, w**2)
        return np.maximum(total, 0.0)

    def smooth(self, signal: FloatArray) -> FloatArray:
        """Smoothed signal, same length; the ``margin`` end samples are edge-affected."""
        return self._convolve(signal, self.smoothing_kernel)

    def derivative(self, signal: FloatArray) -> FloatArray:
        """Time derivative [unit/s], same length; the ``margin`` end samples are edge-affected."""
        return self._convolve(signal, self.derivative_kernel)

    def _convolve(self, signal: FloatArray, kernel: FloatArray) -> FloatArray:
        values = np.asarray(signal, dtype=float)
        if values.size < kernel.size:
            raise ValueError(
                f"need at least {kernel.size} samples to filter, got {values.size}"
            )
        # Edge padding by a cached index: np.pad costs more than the convolution of a frame.
        padded = values[_edge_index(values.size, self.margin)]
        return np.convolve(padded, kernel[::-1], mode="valid")


@lru_cache(maxsize=32)
def _edge_index(size: int, margin: int) -> NDArray[np.intp]:
    """Indices of a signal of ``size`` samples padded by ``margin`` copies of each end."""
    return np.clip(np.arange(-margin, size + margin), 0, size - 1)
