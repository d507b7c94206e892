"""The covariance of a residual's block means from its instruments' noise, block by block.

A group function passes each instrument's white noise through the smoothing kernel
``g`` and the derivative kernel ``g'``, weighted by sensitivities that follow the
operating point (``docs/equations.md``)::

    δMV(t) = Σ_s Σ_j (g_j·a_s(t+j) + g'_j·b_s(t+j))·ε_s(t+j),    ε_s unit white noise

with the instrument's noise level inside ``a_s`` and ``b_s``. The tests see the means of
blocks of the normalised residual ``z(t) = w(t)·r(t)``, so block ``m``'s mean is
``Σ_s Σ_u (a_s(u)·P_m(u) + b_s(u)·Q_m(u))·ε_s(u)`` with ``P_m(u) = Σ_(t in m) w(t)·g_(u-t)/B``
and ``Q_m`` the same with ``g'``, and::

    Cov(x_m, x_k) = Σ_u A(u)·P_m·P_k + C(u)·(P_m·Q_k + Q_m·P_k) + D(u)·Q_m·Q_k

with ``A = Σ_s a_s²``, ``C = Σ_s a_s·b_s``, ``D = Σ_s b_s²``. It holds at every operating
point for the linearised noise, transients and zero crossings included — where ``b``
changes sign inside a block, and the mean of differentiated noise is no longer the
difference of its ends.

The identified parameters' error ``δθ`` (covariance ``V``, eq. (10)) adds the same bias
``d(t)·δθ`` to every sample, ``d`` the residual's gradient with respect to the
parameters, largest where the noise is smallest (a thruster near zero speed): after the
noise predictor, the block means are ``h_m·δθ`` plus white noise, ``h_m`` the block
means of ``w·d`` through the same predictor, and :func:`parameter_filter` learns ``δθ``
from the blocks so far (recursive least squares from the prior ``V``): its innovations
are white over minutes as over seconds, where a fixed predictor would leave the slow
bias to the drift test.

On line, block ``m`` is whitened at its last sample, before the sensitivities of the
next ``margin`` samples are known, so every row of :func:`covariance_rows` takes the
sensitivities beyond block ``m``'s end equal to those of its last sample — on line and
in batch alike, so both give the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from dpfdi.filters import GaussianSmoother

__all__ = [
    "NoiseWeights", "covariance_root", "covariance_rows", "finite", "gradient_means",
    "lags_for", "parameter_filter", "predict", "residue_kernels", "window_blocks",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NoiseWeights:
    """Per-sample description of a normalised residual's noise.

    ``normaliser`` is ``w(t)``, the factor the residual was multiplied by; ``smooth``,
    ``cross`` and ``derivative`` are ``A``, ``C`` and ``D`` (residual units squared);
    ``gradient`` (samples, parameters) is ``d`` and ``covariance`` is ``V``, or None.
    """

    normaliser: FloatArray
    smooth: FloatArray
    cross: FloatArray
    derivative: FloatArray
    smoother: GaussianSmoother
    gradient: FloatArray | None = None
    covariance: FloatArray | None = None

    def __len__(self) -> int:
        return len(self.normaliser)

    def piece(self, start: int, stop: int) -> NoiseWeights:
        """Samples ``start`` to ``stop - 1``."""
        gradient = None if self.gradient is None else self.gradient[start:stop]
        return NoiseWeights(self.normaliser[start:stop], self.smooth[start:stop],
                            self.cross[start:stop], self.derivative[start:stop], self.smoother,
                            gradient, self.covariance)

    def take(self, index: NDArray[np.int64]) -> NoiseWeights:
        """The samples at ``index``, in its order."""
        gradient = None if self.gradient is None else self.gradient[index]
        return NoiseWeights(self.normaliser[index], self.smooth[index], self.cross[index],
                            self.derivative[index], self.smoother, gradient, self.covariance)


def lags_for(smoother: GaussianSmoother, block: int) -> int:
    """Lags over which two block means share noise: the kernels reach ``margin`` samples."""
    return 2 * math.ceil(smoother.margin / block)


def window_blocks(smoother: GaussianSmoother, block: int, lags: int) -> int:
    """Blocks of samples the last row of :func:`covariance_rows` depends on."""
    return max(lags_for(smoother, block) + math.ceil(smoother.margin / block), lags) + 1


def covariance_rows(
    weights: NoiseWeights, block: int, lags: int | None = None
) -> FloatArray:
    """``rows[m, L] = Cov(x_m, x_(m-L))`` for every whole block ``m``, ``L = 0..lags``
    (by default the lags over which the noise reaches); a stream's row of the block that
    just ended is :func:`~dpfdi.detect.last_block.last_row`.

    Samples before the first are taken as absent; beyond block ``m``'s end, row ``m``
    holds the sensitivities of its last sample.

    >>> s = GaussianSmoother()
    >>> n = 400
    >>> w = NoiseWeights(np.ones(n), np.ones(n), np.zeros(n), np.zeros(n), s)
    >>> rows = covariance_rows(w, 10)
    >>> round(float(rows[20, 0] / s.smoothing_gain), 3), round(float(rows[20, 1] / rows[20, 0]), 3)
    (0.708, 0.249)
    """
    smoother = weights.smoother
    margin = smoother.margin
    count = len(weights) // block
    reach = math.ceil(margin / block)
    lags = 2 * reach if lags is None else lags
    if count == 0:
        return np.zeros((0, lags + 1))
    inside = count * block
    normaliser = finite(weights.normaliser[:inside]) / block
    u = np.arange(-margin, inside + margin)
    u_block = u // block
    p, q = _spread(normaliser, u, block, smoother)
    present = (u >= 0) & (u < inside)
    sample = np.clip(u, 0, inside - 1)
    ends = (np.arange(count) + 1) * block - 1

    def values(series: FloatArray) -> tuple[FloatArray, FloatArray]:
        full = np.nan_to_num(np.asarray(series[:inside], dtype=float))
        return np.where(present, full[sample], 0.0), full[ends]

    (a_u, a_end), (c_u, c_end), (d_u, d_end) = (
        values(weights.smooth), values(weights.cross), values(weights.derivative)
    )
    rows = np.zeros((count, lags + 1))
    for k in range(2 * reach + 1):
        m = u_block + k - reach
        # m grows with u: the u whose block m exists are one run of them, a slice.
        keep = slice(int(np.searchsorted(m, 0)), int(np.searchsorted(m, count)))
        if keep.start >= keep.stop:
            continue
        blocks = m[keep]
        if k >= reach:  # u inside or before block m: its own sensitivities
            a, c, d = a_u[keep], c_u[keep], d_u[keep]
        else:  # u after block m's end: held at its last sample
            a, c, d = a_end[blocks], c_end[blocks], d_end[blocks]
        pk, qk = p[keep, k], q[keep, k]
        # A·P_k·P_l + C·(P_k·Q_l + Q_k·P_l) + D·Q_k·Q_l = x·P_l + y·Q_l
        x, y = a * pk + c * qk, c * pk + d * qk
        for lag in range(0, min(k, lags) + 1):
            other = k - lag
            term = x * p[keep, other] + y * q[keep, other]
            rows[:, lag] += np.bincount(blocks, weights=term, minlength=count)
    return rows


def finite(values: FloatArray) -> FloatArray:
    """``values`` with NaN and infinities as zeros (no copy when all are finite)."""
    values = np.asarray(values, dtype=float)
    return values if np.isfinite(values).all() else np.nan_to_num(values)


def gradient_means(weights: NoiseWeights, block: int) -> FloatArray | None:
    """``d̄_m``, the block means of ``w·d`` (None without a gradient)."""
    if weights.gradient is None or weights.covariance is None:
        return None
    count = len(weights) // block
    inside = count * block
    normaliser = finite(weights.normaliser[:inside]) / block
    gradient = finite(weights.gradient[:inside])
    return np.asarray((normaliser[:, None] * gradient).reshape(count, block, -1).sum(axis=1))


def parameter_filter(
    values: FloatArray, regressors: FloatArray, root: FloatArray,
    information: FloatArray | None = None, vector: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Innovations of ``values = regressors·δθ + white unit noise`` with ``δθ ~ N(0, V)``
    learnt from the blocks before each (recursive least squares, information form).

    ``root`` is ``L`` with ``V = L·Lᵀ`` (:func:`covariance_root`); ``information`` and
    ``vector`` continue a previous call (in the coordinates ``δθ = L·u``); returns
    ``(innovations, information, vector)``. Blocks whose value or regressors are not
    finite give NaN and teach nothing.
    """
    size = root.shape[1]
    h = np.asarray(regressors, dtype=float) @ root
    usable = np.isfinite(values) & np.all(np.isfinite(h), axis=1)
    h = np.where(usable[:, None], h, 0.0)
    y = np.where(usable, values, 0.0)
    start = np.eye(size) if information is None else np.asarray(information, dtype=float)
    known = np.zeros(size) if vector is None else np.asarray(vector, dtype=float)
    steps = np.einsum("mi,mj->mij", h, h)
    before = start + np.concatenate([np.zeros((1, size, size)), np.cumsum(steps, axis=0)[:-1]])
    learnt = known + np.concatenate([np.zeros((1, size)), np.cumsum(h * y[:, None], axis=0)[:-1]])
    estimate = np.linalg.solve(before, learnt[..., None])[..., 0]
    spread = np.einsum("mi,mi->m", h, np.linalg.solve(before, h[..., None])[..., 0])
    out = np.where(usable, (y - np.sum(h * estimate, axis=1)) / np.sqrt(1.0 + spread), np.nan)
    return out, before[-1] + steps[-1], learnt[-1] + h[-1] * y[-1]


def covariance_root(covariance: FloatArray) -> FloatArray:
    """``L`` with ``L·Lᵀ = V`` (V symmetric, possibly singular)."""
    symmetric = (np.asarray(covariance, dtype=float) + np.asarray(covariance, dtype=float).T) / 2
    values, vectors = np.linalg.eigh(symmetric)
    return np.asarray(vectors * np.sqrt(np.clip(values, 0.0, None)))


def _spread(
    normaliser: FloatArray, u: NDArray[np.int64], block: int, smoother: GaussianSmoother
) -> tuple[FloatArray, FloatArray]:
    """``P`` and ``Q`` at each ``u``, one column per block from ``u``'s own minus ``reach``
    to plus ``reach``: ``Σ_(t in that block) w(t)·g_(u-t)`` (and with ``g'``).

    With ``ρ = u mod block``, the block of ``t = u - j`` relative to ``u``'s is
    ``floor((ρ - j)/block)`` whatever ``u``'s block, so the samples of one residue share
    one (window × columns) matrix.
    """
    margin = smoother.margin
    inside = len(normaliser)
    extended = np.zeros(inside + 4 * margin)
    extended[2 * margin : 2 * margin + inside] = normaliser
    windows = np.lib.stride_tricks.sliding_window_view(extended, 2 * margin + 1)
    # u is a run of consecutive samples: their windows are a slice, not a copy.
    rows = windows[int(u[0]) + margin : int(u[0]) + margin + len(u)]
    # rows[., i] = w(u - margin + i), i.e. j = margin - i
    smooth, derivative = residue_kernels(smoother, block)
    if len(u) <= 4 * block + 4 * margin:  # a stream's few samples: one product
        residues = u % block
        return (np.einsum("ui,uic->uc", rows, smooth[residues]),
                np.einsum("ui,uic->uc", rows, derivative[residues]))
    columns = smooth.shape[2]
    both = _joined_kernels(smoother, block)
    p = np.zeros((len(u), columns))
    q = np.zeros_like(p)
    # Those of one residue are every block-th of them: one product gives P and Q.
    first_residue = int(u[0]) % block
    for rho in range(block):
        start = (rho - first_residue) % block
        if start < len(u):
            product = rows[start::block] @ both[rho]
            p[start::block], q[start::block] = product[:, :columns], product[:, columns:]
    return p, q


@lru_cache(maxsize=64)
def _joined_kernels(smoother: GaussianSmoother, block: int) -> FloatArray:
    """:func:`residue_kernels` side by side: each residue's (window × 2·columns) matrix."""
    smooth, derivative = residue_kernels(smoother, block)
    return np.concatenate([smooth, derivative], axis=2)


@lru_cache(maxsize=64)
def residue_kernels(smoother: GaussianSmoother, block: int) -> tuple[FloatArray, FloatArray]:
    """For each residue, the (window × columns) matrices of ``g`` and ``g'``."""
    margin = smoother.margin
    reach = math.ceil(margin / block)
    offsets = np.arange(-margin, margin + 1)[::-1]  # j of each window column
    g = smoother.smoothing_kernel[offsets + margin]
    h = smoother.derivative_kernel[offsets + margin]
    smooth = np.zeros((block, len(offsets), 2 * reach + 1))
    derivative = np.zeros_like(smooth)
    for rho in range(block):
        column = (rho - offsets) // block + reach
        smooth[rho, np.arange(len(offsets)), column] = g
        derivative[rho, np.arange(len(offsets)), column] = h
    return smooth, derivative


def predict(
    rows: FloatArray, means: FloatArray, order: int, extra: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray | None]:
    """Stage-1 innovations: each block mean minus its best linear prediction from the
    ``order`` previous ones under the covariance ``rows``, over the prediction error's
    standard deviation; and ``extra`` (blocks, k) through the same filter. NaN where a
    mean in the history is missing or the covariance is degenerate (a stream's last block
    alone: :func:`~dpfdi.detect.last_block.predict_last`)."""
    count = len(means)
    lags = rows.shape[1] - 1
    blocks = np.arange(count)
    # Entry (i, j), i <= j, of block m's matrix is row m - i at lag j - i.
    first, second = np.triu_indices(order + 1)
    near = second - first <= lags
    first, second = first[near], second[near]
    padded = np.vstack([np.full((1, lags + 1), np.nan), rows])
    source = blocks[:, None] - first[None, :]
    entries = padded[np.where(source >= 0, source + 1, 0), (second - first)[None, :]]
    sigma = np.zeros((len(blocks), order + 1, order + 1))
    sigma[:, first, second] = entries
    sigma[:, second, first] = entries
    # Each block's series and the order before it, newest first: the means, then extra.
    series = np.asarray(means, dtype=float)[:, None]
    if extra is not None:
        series = np.column_stack([series, np.asarray(extra, dtype=float)])
    lagged = blocks[:, None] - np.arange(order + 1)[None, :]
    recent = np.vstack([np.full((1, series.shape[1]), np.nan), series])[
        np.where(lagged >= 0, lagged + 1, 0)]
    usable = np.all(np.isfinite(recent[:, :, 0]), axis=1) & np.all(
        np.isfinite(sigma.reshape(len(blocks), -1)), axis=1
    ) & (sigma[:, 0, 0] > 0.0)
    out = np.full((len(blocks), series.shape[1]), np.nan)
    if usable.any():
        past = sigma[usable, 1:, 1:]
        cross = sigma[usable, 1:, 0]
        ridge = 1e-12 * np.trace(past, axis1=1, axis2=2)[:, None, None] * np.eye(order)
        phi = np.linalg.solve(past + ridge, cross[..., None])[..., 0]
        variance = sigma[usable, 0, 0] - np.sum(phi * cross, axis=1)
        good = variance > 1e-12 * sigma[usable, 0, 0]
        residual = recent[usable, 0] - np.einsum("mk,mkc->mc", phi, recent[usable, 1:])
        out[np.flatnonzero(usable)[good]] = residual[good] / np.sqrt(variance[good])[:, None]
    return out[:, 0], None if extra is None else out[:, 1:]
