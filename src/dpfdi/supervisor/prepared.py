"""Stage 1 of a residual's announced blocks, computed for all of them at once.

When a replay is read ahead (:mod:`~dpfdi.supervisor.lookahead`), the residual's next
frames are known before they are pushed: the covariance rows, the gradient means,
the noise predictor and the parameter filter of every block they complete are then
computed in one pass — the batch functions of :mod:`~dpfdi.detect.block_noise`, which
give the numbers of the block-by-block stream to rounding (the batch and stream
tests hold each to the other) — and the stream takes each block's values as the
block ends. The tests themselves still run block by block.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import (
    NoiseWeights,
    covariance_root,
    covariance_rows,
    gradient_means,
    predict,
)
from dpfdi.detect.decorrelate import NOISE_ORDER
from dpfdi.filters import GaussianSmoother

__all__ = ["PreparedBlock", "PreparedBlocks", "StreamMemory", "block_means", "filter_states",
           "prepare_blocks"]

FloatArray = NDArray[np.float64]

#: One push of a residual: its values, their validity and their noise weights.
Piece = tuple[FloatArray, NDArray[np.bool_], NoiseWeights | None]


@dataclass(frozen=True)
class PreparedBlock:
    """Stage 1 of one block: the mean it was computed from and what the stream keeps."""

    mean: float
    row: FloatArray
    gradient: FloatArray
    stage: float
    information: FloatArray
    vector: FloatArray


class PreparedBlocks:
    """Stage 1 of consecutive blocks, by the stream index at each one's end: arrays, a
    :class:`PreparedBlock` made only for a block asked for alone."""

    def __init__(self, ends: list[int], means: list[float], rows: FloatArray,
                 gradients: FloatArray, stages: list[float], informations: FloatArray,
                 vectors: FloatArray) -> None:
        self._at = {end: k for k, end in enumerate(ends)}
        self._means, self._stages = means, stages
        self._rows, self._gradients = rows, gradients
        self._informations, self._vectors = informations, vectors

    @staticmethod
    def none() -> PreparedBlocks:
        """No block prepared."""
        nothing = np.zeros((0, 0))
        return PreparedBlocks([], [], nothing, nothing, [], nothing, nothing)

    def __len__(self) -> int:
        return len(self._at)

    def pop(self, end: int) -> PreparedBlock | None:
        """The block ending at stream index ``end``, no longer prepared (None: not
        prepared)."""
        k = self._at.pop(end, None)
        return None if k is None else self._block(k)

    def stages(self, ends: list[int], means: list[float]) -> list[float] | None:
        """Stage 1 of the blocks ending at ``ends``, if each is prepared from that mean."""
        at, prepared, out = self._at, self._means, []
        for end, mean in zip(ends, means, strict=True):
            k = at.get(end)
            if k is None or not (prepared[k] == mean or (math.isnan(prepared[k])
                                                         and math.isnan(mean))):
                return None
            out.append(self._stages[k])
        return out

    def consume(self, ends: list[int]) -> tuple[list[PreparedBlock], PreparedBlock | None]:
        """Take the blocks ending at ``ends`` (all prepared, in order): the last ``keep``
        of them made whole (a stream keeps that many rows), and the last one."""
        positions = [self._at.pop(end) for end in ends]
        kept = [self._block(k) for k in positions[-(NOISE_ORDER + 1) :]]
        return kept, kept[-1] if kept else None

    def _block(self, k: int) -> PreparedBlock:
        return PreparedBlock(self._means[k], self._rows[k], self._gradients[k],
                             self._stages[k], self._informations[k], self._vectors[k])


@dataclass(frozen=True)
class StreamMemory:
    """What stage 1 of a stream remembers before the announced pushes."""

    block: int
    index: int
    total: float
    valid: bool
    weights: FloatArray
    gradient: FloatArray | None
    size: int | None
    smoother: GaussianSmoother | None
    covariance: FloatArray | None
    root: FloatArray | None
    rows: Sequence[FloatArray]
    means: Sequence[float]
    gradients: Sequence[FloatArray | None]
    information: FloatArray | None
    vector: FloatArray | None


def prepare_blocks(memory: StreamMemory, pieces: Sequence[Piece]) -> PreparedBlocks:
    """Stage 1 of every block the ``pieces`` complete, by the stream index at its end;
    none when a block needs what a batch cannot give (no weights yet, a window not yet
    full, another model's covariance)."""
    if not _steady(memory, pieces):
        return PreparedBlocks.none()
    assert memory.covariance is not None and memory.smoother is not None
    block = memory.block
    values = np.concatenate([np.asarray(z, dtype=float) for z, _, _ in pieces])
    valid = np.concatenate([np.asarray(ok, dtype=bool) for _, ok, _ in pieces])
    ends, means, _, _ = block_means(values, valid, block, memory.index, memory.total,
                                    memory.valid)
    if not ends:
        return PreparedBlocks.none()
    weights = [w for _, _, w in pieces if w is not None]
    new = np.concatenate([np.array([w.normaliser, w.smooth, w.cross, w.derivative], dtype=float)
                          for w in weights], axis=1)
    gradient = np.concatenate([memory.gradient, *[np.asarray(w.gradient, dtype=float)
                                                   for w in weights]])
    every = np.concatenate([memory.weights, new], axis=1)
    first = memory.index - memory.weights.shape[1]  # stream index of the window's first
    offset = (-first) % block  # whole blocks from the window's first boundary on
    normaliser, smooth, cross, derivative = every[:, offset:]
    aligned = NoiseWeights(normaliser, smooth, cross, derivative, memory.smoother,
                           gradient[offset:], memory.covariance)
    rows = covariance_rows(aligned, block, NOISE_ORDER)
    averages = gradient_means(aligned, block)
    assert averages is not None
    positions = [(end - first - offset) // block - 1 for end in ends]
    new_rows = rows[positions]
    new_gradients = averages[positions]
    history = len(memory.rows)
    stage, regressors = predict(
        np.vstack([np.array(memory.rows), new_rows]),
        np.concatenate([np.asarray(memory.means, dtype=float), means]), NOISE_ORDER,
        np.vstack([np.array(memory.gradients, dtype=float), new_gradients]))
    assert regressors is not None
    root = memory.root if memory.root is not None else covariance_root(memory.covariance)
    out, informations, vectors = filter_states(stage[history:], regressors[history:], root,
                                               memory.information, memory.vector)
    return PreparedBlocks(ends, means, new_rows, new_gradients, out.tolist(), informations,
                          vectors)


def block_means(
    values: FloatArray, valid: NDArray[np.bool_], block: int, index: int, total: float,
    good: bool,
) -> tuple[list[int], list[float], float, bool]:
    """The stream index at the end of each block the ``values`` complete and its mean,
    summed exactly as the stream sums them, one sample after the other, from the running
    block's ``total`` and validity at stream ``index`` (NaN: a sample not valid); then
    the running block's total and validity after them."""
    first = block - index % block  # samples completing the running block
    count = len(values)
    added = np.where(valid, values, 0.0)
    usable = valid & np.isfinite(values)
    if first > count:
        for value in added.tolist():
            total += value
        return [], [], total, good and bool(usable.all())
    whole = (count - first) // block
    for value in added[:first].tolist():
        total += value
    sums, oks = [total], [good and bool(usable[:first].all())]
    if whole:
        rows = added[first : first + whole * block].reshape(whole, block)
        column = rows[:, 0].copy()
        for k in range(1, block):
            column += rows[:, k]  # left to right, as the stream adds them
        sums.extend(column.tolist())
        complete = np.asarray(usable[first : first + whole * block]).reshape(whole, block)
        oks.extend(np.asarray(complete.all(axis=1), dtype=bool).tolist())
    ends = list(range(index + first, index + first + whole * block + 1, block))
    rest = first + whole * block
    total = 0.0
    for value in added[rest:].tolist():
        total += value
    means = [s / block if ok else math.nan for s, ok in zip(sums, oks, strict=True)]
    return ends, means, total, bool(usable[rest:].all())


def _steady(memory: StreamMemory, pieces: Sequence[Piece]) -> bool:
    """Whether the stream is past its start and every piece carries this model's weights."""
    if memory.smoother is None or memory.covariance is None or memory.gradient is None:
        return False
    if memory.size is None or memory.weights.shape[1] < memory.size:
        return False
    if len(memory.rows) != NOISE_ORDER + 1 or any(g is None for g in memory.gradients):
        return False
    for _, _, weights in pieces:
        if weights is None or weights.gradient is None or weights.smoother != memory.smoother:
            return False
        if weights.covariance is None or (weights.covariance is not memory.covariance
                                          and not np.array_equal(weights.covariance,
                                                                 memory.covariance)):
            return False
    return True


def filter_states(
    values: FloatArray, regressors: FloatArray, root: FloatArray,
    information: FloatArray | None, vector: FloatArray | None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`~dpfdi.detect.block_noise.parameter_filter` of several blocks, with the
    filter's memory (information matrix and vector) after each block."""
    size = root.shape[1]
    h = np.asarray(regressors, dtype=float) @ root
    usable = np.isfinite(values) & np.all(np.isfinite(h), axis=1)
    h = np.where(usable[:, None], h, 0.0)
    y = np.where(usable, values, 0.0)
    start = np.eye(size) if information is None else np.asarray(information, dtype=float)
    known = np.zeros(size) if vector is None else np.asarray(vector, dtype=float)
    steps = np.cumsum(np.einsum("mi,mj->mij", h, h), axis=0)
    learnt = np.cumsum(h * y[:, None], axis=0)
    after, taught = start + steps, known + learnt
    before = np.concatenate([start[None], after[:-1]])
    prior = np.concatenate([known[None], taught[:-1]])
    estimate = np.linalg.solve(before, prior[..., None])[..., 0]
    spread = np.einsum("mi,mi->m", h, np.linalg.solve(before, h[..., None])[..., 0])
    out = np.where(usable, (y - np.sum(h * estimate, axis=1)) / np.sqrt(1.0 + spread), np.nan)
    return out, after, taught
