"""Stage 1 of the block that just ended, as a residual's stream computes it on line.

:mod:`~dpfdi.detect.block_noise` computes the covariance rows, the noise predictor and
the parameter filter of every block of a record at once. A stream needs them for one
block at its last sample, from the few samples near it: with arrays that small numpy's
calls cost more than the arithmetic, so these functions give the same numbers (to
rounding) by the compiled steps of :mod:`~dpfdi.detect.compiled`, a call each. The
matrices they reuse at every block are computed once per kernel, block size and order.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import residue_kernels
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
    normaliser = np.ascontiguousarray(recent[0, -size:], dtype=float)
    sensitivities = np.ascontiguousarray(recent[1:, -(size - margin):], dtype=float)
    return np.asarray(_compiled().block_row(normaliser, sensitivities,
                                            *_sparse_plan(smoother, block, lags), block, lags,
                                            margin))


@lru_cache(maxsize=64)
def _sparse_plan(
    smoother: GaussianSmoother, block: int, lags: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]:
    """:func:`_row_plan` by its rows' nonzero entries: where each row's start, their
    columns and values."""
    plan = _row_plan(smoother, block, lags)
    rows, columns = np.nonzero(plan)
    starts = np.searchsorted(rows, np.arange(len(plan) + 1)).astype(np.int64)
    return starts, columns.astype(np.int64), np.ascontiguousarray(plan[rows, columns])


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
    return np.asarray(_compiled().gradient_mean(
        np.ascontiguousarray(normaliser[-block:], dtype=float),
        np.ascontiguousarray(gradient[-block:], dtype=float)))


def predict_last(
    rows: FloatArray, means: FloatArray, order: int, extra: FloatArray | None
) -> tuple[float, FloatArray | None]:
    """:func:`~dpfdi.detect.block_noise.predict` of the last of exactly ``order + 1``
    blocks: its stage-1 innovation (NaN where a mean is missing or the covariance is
    degenerate) and ``extra``'s last row through the same predictor."""
    if len(rows) != order + 1:
        raise ValueError(f"predict_last needs the rows of exactly {order + 1} blocks")
    stage, regressor = _compiled().predict(
        np.ascontiguousarray(rows, dtype=float), np.ascontiguousarray(means, dtype=float),
        np.zeros((order + 1, 0)) if extra is None else np.ascontiguousarray(extra, dtype=float))
    return float(stage), None if extra is None else regressor


def filter_step(
    value: float, h: FloatArray, information: FloatArray | None, vector: FloatArray | None
) -> tuple[float, FloatArray, FloatArray]:
    """:func:`~dpfdi.detect.block_noise.parameter_filter` of one block: its innovation
    (NaN when its value or regressors are not finite, which then teach nothing) and the
    filter's memory after it."""
    size = len(h)
    before = np.eye(size) if information is None else information
    known = np.zeros(size) if vector is None else vector
    innovation, after, learnt = _compiled().filter_update(
        float(value), np.ascontiguousarray(h, dtype=float),
        np.ascontiguousarray(before, dtype=float), np.ascontiguousarray(known, dtype=float))
    return float(innovation), after, learnt


@lru_cache(maxsize=1)
def _compiled() -> Any:
    """The compiled steps (numba imported when a stream first steps a block alone)."""
    import dpfdi.detect.compiled

    return dpfdi.detect.compiled
