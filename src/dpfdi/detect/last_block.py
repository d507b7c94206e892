"""Stage 1 of the block that just ended, as a residual's stream computes it on line.

:mod:`~dpfdi.detect.block_noise` computes the covariance rows, the noise predictor and
the parameter filter of every block of a record at once. A stream needs them for one
block at its last sample, from the few samples near it: with arrays that small the calls
cost more than the arithmetic, so these functions give the same numbers (to rounding)
with as few array operations as they can. The matrices they reuse at every block are
computed once per kernel, block size and order.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import finite, residue_kernels
from dpfdi.filters import GaussianSmoother

__all__ = ["filter_step", "last_gradient_mean", "last_row", "predict_last"]

FloatArray = NDArray[np.float64]


def last_row(recent: FloatArray, smoother: GaussianSmoother, block: int, lags: int) -> FloatArray:
    """The covariance row of the block ending at the last sample of ``recent``.

    ``recent`` (4, samples) holds the normaliser ``w`` and the sensitivities ``A``, ``C``
    and ``D`` of at least ``block + 2·margin`` samples up to the block's end; the result
    is :func:`~dpfdi.detect.block_noise.covariance_rows`' row of that block, lags 0 to
    ``lags`` (the sensitivities beyond its end held at its last sample, as there).

    >>> from dpfdi.detect.block_noise import NoiseWeights, covariance_rows
    >>> s = GaussianSmoother()
    >>> rng = np.random.default_rng(1)
    >>> w = rng.uniform(0.5, 2.0, (4, 200))
    >>> rows = covariance_rows(NoiseWeights(*w, s), 10, 8)
    >>> bool(np.allclose(last_row(w[:, -50:], s, 10, 8), rows[-1]))
    True
    """
    margin = smoother.margin
    size = block + 2 * margin
    plan = _row_plan(smoother, block, lags)
    # Every P and Q the row needs, as one product with the normaliser near the block.
    spread = plan @ (finite(recent[0, -size:]) / block)
    # A, C, D from margin before the block's start on, held past its end.
    held = np.empty((3, size))
    held[:, : size - margin] = finite(recent[1:, -(size - margin):])
    held[:, size - margin :] = held[:, size - margin - 1 : size - margin]
    # (A·P + C·Q) against every P of the blocks before, then (C·P + D·Q) against every Q.
    mixed = held[:2].ravel() * spread[: 2 * size] + held[1:].ravel() * spread[2 * size : 4 * size]
    return np.asarray(mixed @ spread[4 * size :].reshape(2 * size, lags + 1))


@lru_cache(maxsize=64)
def _row_plan(smoother: GaussianSmoother, block: int, lags: int) -> FloatArray:
    """The matrix that turns the normaliser of the ``block + 2·margin`` samples up to the
    last block's end into: at each ``u`` near the block (from ``margin`` before its
    start to ``margin`` after its end) its ``P`` twice, its ``Q`` twice, then ``P`` of
    the blocks 0 to ``lags`` before it and the same of ``Q`` (zero where that block
    shares no noise with ``u``)."""
    margin = smoother.margin
    reach = math.ceil(margin / block)
    size = block + 2 * margin
    relative = np.arange(-margin, block + margin)  # u minus the last block's start
    smooth, derivative = residue_kernels(smoother, block)
    residues = relative % block
    mine = reach - relative // block
    other = mine[:, None] - np.arange(lags + 1)[None, :]
    usable = (other >= 0) & (mine[:, None] <= 2 * reach)
    other = np.clip(other, 0, None)
    # u's window of normaliser samples starts at index u' (its position) of the samples
    # near the block and is 2·margin + 1 long; the part past the last sample is zero.
    width = 2 * margin + 1
    columns = np.arange(width)
    own, before = [], []
    for kernels in (smooth, derivative):
        per_u = kernels[residues]  # (u, window, block columns)
        full = np.zeros((size, size + width, per_u.shape[2]))
        full[np.arange(size)[:, None], np.arange(size)[:, None] + columns[None, :]] = per_u
        full = full[:, :size]  # (u, sample, block column)
        at = np.arange(size)
        own.append(full[at, :, mine])
        before.append(np.where(usable[:, :, None], full[at[:, None], :, other], 0.0))
    (pm, qm), (po, qo) = own, before
    plan = np.concatenate([pm, pm, qm, qm, po.reshape(-1, size), qo.reshape(-1, size)])
    plan.setflags(write=False)
    return plan


def last_gradient_mean(normaliser: FloatArray, gradient: FloatArray, block: int) -> FloatArray:
    """``d̄`` of the last block: the mean of ``w·d`` over its ``block`` samples, the last
    of ``normaliser`` (samples,) and ``gradient`` (samples, parameters)."""
    return np.asarray((finite(normaliser[-block:]) / block) @ finite(gradient[-block:]))


def predict_last(
    rows: FloatArray, means: FloatArray, order: int, extra: FloatArray | None
) -> tuple[float, FloatArray | None]:
    """:func:`~dpfdi.detect.block_noise.predict` of the last of exactly ``order + 1``
    blocks: its stage-1 innovation (NaN where a mean is missing or the covariance is
    degenerate) and ``extra``'s last row through the same predictor."""
    source, lag = _symmetric_plan(order)
    sigma = rows[source, lag]
    if not (sigma[0, 0] > 0.0 and np.isfinite(means).all() and np.isfinite(sigma).all()):
        return math.nan, None if extra is None else np.full(extra.shape[1], np.nan)
    past, cross = sigma[1:, 1:], sigma[1:, 0]
    ridged = past.copy()
    ridged.flat[:: order + 1] += 1e-12 * past.trace()
    phi = _solve(ridged, cross)
    variance = sigma[0, 0] - phi @ cross
    if not variance > 1e-12 * sigma[0, 0]:
        return math.nan, None if extra is None else np.full(extra.shape[1], np.nan)
    spread = math.sqrt(variance)
    stage = (means[-1] - phi @ means[-2::-1]) / spread
    if extra is None:
        return float(stage), None
    return float(stage), (extra[-1] - phi @ extra[-2::-1]) / spread


@lru_cache(maxsize=16)
def _symmetric_plan(order: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Entry (i, j) of the last block's matrix is row ``order - min(i, j)`` at lag ``|i - j|``."""
    i, j = np.indices((order + 1, order + 1))
    return order - np.minimum(i, j), np.abs(i - j)


def filter_step(
    value: float, h: FloatArray, information: FloatArray | None, vector: FloatArray | None
) -> tuple[float, FloatArray, FloatArray]:
    """:func:`~dpfdi.detect.block_noise.parameter_filter` of one block: its innovation
    (NaN when its value or regressors are not finite, which then teach nothing) and the
    filter's memory after it."""
    size = len(h)
    before = _identity(size) if information is None else information
    known = np.zeros(size) if vector is None else vector
    if not (math.isfinite(value) and np.isfinite(h).all()):
        return math.nan, np.array(before, dtype=float), np.array(known, dtype=float)
    sides = np.empty((size, 2))
    sides[:, 0] = known
    sides[:, 1] = h
    solved = _solve(before, sides)
    innovation = float((value - h @ solved[:, 0]) / math.sqrt(1.0 + h @ solved[:, 1]))
    return innovation, before + h[:, None] * h[None, :], known + h * value


def _solve(matrix: FloatArray, sides: FloatArray) -> FloatArray:
    """``np.linalg.solve`` of one small system, by the same LAPACK routine (LU with
    partial pivoting) called directly: a block's step solves two, and numpy's wrapper
    costs four times the arithmetic. A singular matrix raises as numpy does."""
    _, _, solution, info = _dgesv()(matrix, sides)
    if info != 0:
        return np.asarray(np.linalg.solve(matrix, sides), dtype=np.float64)
    return np.asarray(solution, dtype=np.float64)


@lru_cache(maxsize=1)
def _dgesv() -> Any:
    """LAPACK's dgesv (scipy.linalg imported when a stream first needs it)."""
    from scipy.linalg.lapack import dgesv

    return dgesv


@lru_cache(maxsize=16)
def _identity(size: int) -> FloatArray:
    identity = np.eye(size)
    identity.setflags(write=False)
    return identity
