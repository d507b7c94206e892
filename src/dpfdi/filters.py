"""Noise-robust smoothing and differentiation by a Gaussian kernel.

The same kernel ``g`` smooths every signal and its exact derivative ``g'``
differentiates, so that a linear-in-parameters relation between signals and
their derivatives still holds, exactly, between the filtered signals:
``g * (dx/dt) = g' * x``. Raw finite differences of a noisy speed reading
would multiply its noise by ``1/dt``; the kernel derivative keeps it small.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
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

    def __hash__(self) -> int:
        # Made once: a smoother keys the caches of the kernels' matrices, call after call.
        return self._hash

    @cached_property
    def _hash(self) -> int:
        return hash((self.width, self.sample_rate, self.reach))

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
        return self.noise_variance([(smooth_weight, derivative_weight)])

    def noise_variance(
        self, sources: Iterable[tuple[FloatArray, FloatArray | None]]
    ) -> FloatArray:
        """Variance of ``Σ_s g*(a_s·e_s) + g'*(b_s·e_s)`` for independent unit white noises
        ``e_s``: :meth:`propagate` of every source (``(a_s, b_s)``, ``b_s`` None for none
        through ``g'``), summed before it is filtered."""
        smooth = cross = derivative = None
        for a, b in sources:
            a = np.asarray(a, dtype=float)
            smooth = a * a if smooth is None else smooth + a * a
            if b is not None:
                b = np.asarray(b, dtype=float)
                cross = a * b if cross is None else cross + a * b
                derivative = b * b if derivative is None else derivative + b * b
        if smooth is None:
            raise ValueError("noise_variance needs at least one source")
        if cross is None or derivative is None:
            return np.maximum(self._filter(smooth, "g²"), 0.0)
        filtered: Sequence[FloatArray]
        if smooth.shape == cross.shape == derivative.shape:
            filtered = list(self._filter_all(np.array([smooth, cross, derivative]),
                                             _NOISE_KERNELS))
        else:  # sensitivities of different shapes, broadcast: each filtered alone
            filtered = [self._filter(x, name)
                        for x, name in zip((smooth, cross, derivative), _NOISE_KERNELS,
                                           strict=True)]
        return np.maximum(filtered[0] + (2.0 * filtered[1] + filtered[2]), 0.0)

    def smooth(self, signal: FloatArray) -> FloatArray:
        """Smoothed signal, same length; the ``margin`` end samples are edge-affected.

        A 2-D ``signal`` holds one signal per row, each filtered alone."""
        return self._filter(signal, "g")

    def derivative(self, signal: FloatArray) -> FloatArray:
        """Time derivative [unit/s], same length; the ``margin`` end samples are edge-affected.

        A 2-D ``signal`` holds one signal per row, each filtered alone."""
        return self._filter(signal, "g'")

    def average(self, signal: FloatArray) -> FloatArray:
        """The mean over the kernel's length, centred, ends padded by copies."""
        return self._filter(signal, "mean")

    @cached_property
    def _kernels(self) -> dict[str, FloatArray]:
        """The kernels by name: ``g``, ``g'``, those of the noise variance and the mean."""
        g, w = self.smoothing_kernel, self.derivative_kernel
        return {"g": g, "g'": w, "g²": g**2, "g·g'": g * w, "g'²": w**2,
                "mean": np.ones(len(g)) / len(g)}

    @cached_property
    def _matrices(self) -> dict[tuple[str | tuple[str, ...], int], FloatArray]:
        """The filters of short signals as matrices, by kernel and length (made as needed)."""
        return {}

    def _filter_all(self, signals: FloatArray, kernel_names: tuple[str, ...]) -> FloatArray:
        """Each of ``signals`` (its first axis) through its kernel: a frame's window in one
        product, as :meth:`_filter` filters one signal."""
        size = signals.shape[-1]
        if not (self._kernels["g"].size <= size <= _MATRIX_SAMPLES
                and np.isfinite(signals).all()):
            return np.stack([self._filter(signal, name)
                             for signal, name in zip(signals, kernel_names, strict=True)])
        matrices = self._matrices.get((kernel_names, size))
        if matrices is None:
            matrices = np.stack([self._matrix(name, size) for name in kernel_names])
            matrices.setflags(write=False)
            self._matrices[(kernel_names, size)] = matrices
        shape = signals.shape
        flat = signals.reshape(len(kernel_names), -1, size)
        return np.asarray(np.matmul(flat, matrices).reshape(shape))

    def window_filters(self, size: int, *kernel_names: str) -> tuple[FloatArray, ...] | None:
        """The filters of a window of ``size`` samples through each kernel (``g``, ``g'``,
        ``g²``, ``g·g'``, ``g'²``) as the matrices ``M`` a finite window ``x`` is filtered
        by, ``x @ M`` (its ends padded by copies), or None for a signal too short or too
        long to be filtered so."""
        if not self._kernels["g"].size <= size <= _MATRIX_SAMPLES:
            return None
        return tuple(self._matrix(name, size) for name in kernel_names)

    def _matrix(self, kernel_name: str, size: int) -> FloatArray:
        """The filter of ``size`` samples through the kernel, as a matrix (made once)."""
        matrix = self._matrices.get((kernel_name, size))
        if matrix is None:
            matrix = self._matrices[(kernel_name, size)] = _filter_matrix(
                self._kernels[kernel_name], size, self.margin)
        return matrix

    def _filter(self, signal: FloatArray, kernel_name: str) -> FloatArray:
        """``signal`` (its last axis: time) through the kernel, its ends padded by copies."""
        values = np.asarray(signal, dtype=float)
        kernel = self._kernels[kernel_name]
        size = values.shape[-1] if values.ndim else 0
        if size < kernel.size:
            raise ValueError(f"need at least {kernel.size} samples to filter, got {size}")
        if size <= _MATRIX_SAMPLES and np.isfinite(values).all():
            # A frame's window: one product filters every signal of it.
            return np.asarray(values @ self._matrix(kernel_name, size))
        # Edge padding by a cached index: np.pad costs more than the convolution of a frame.
        padded = values[..., _edge_index(size, self.margin)]
        if padded.ndim == 1:
            return np.convolve(padded, kernel[::-1], mode="valid")
        rows = padded.reshape(-1, padded.shape[-1])
        return np.array([np.convolve(row, kernel[::-1], mode="valid") for row in rows]
                        ).reshape(values.shape)


#: Longest signal filtered by a matrix product rather than a convolution: a product
#: filters many short signals in one call, a convolution costs a call per signal.
#: Non-finite values are convolved, so that they reach only the kernel's neighbours.
_MATRIX_SAMPLES = 96

#: The kernels of a noise variance's three terms (a·a, a·b, b·b).
_NOISE_KERNELS = ("g²", "g·g'", "g'²")


def _filter_matrix(kernel: FloatArray, size: int, margin: int) -> FloatArray:
    """``M`` with ``x @ M`` the correlation of ``x`` (``size`` samples, its ends padded by
    ``margin`` copies) with ``kernel``."""
    taps = np.arange(len(kernel))
    at = np.arange(size)
    source = np.clip(at[:, None] + taps[None, :] - margin, 0, size - 1)
    matrix = np.zeros((size, size))
    np.add.at(matrix, (source.ravel(), np.repeat(at, len(kernel))), np.tile(kernel, size))
    matrix.setflags(write=False)
    return matrix


@lru_cache(maxsize=32)
def _edge_index(size: int, margin: int) -> NDArray[np.intp]:
    """Indices of a signal of ``size`` samples padded by ``margin`` copies of each end."""
    return np.clip(np.arange(-margin, size + margin), 0, size - 1)
