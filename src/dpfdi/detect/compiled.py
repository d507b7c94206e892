"""The per-block steps of the tests on line, compiled (numba).

On line a residual's stream takes one block at a time: its tests and its stage 1 work
on arrays of a few dozen numbers, where each numpy call costs more than its arithmetic
(about a microsecond a call, dozens of calls a block). Compiled, a block's step costs a
call. The results are those of the array code they replace, with the same operations in
the same order (no fast-math), and the batch paths, which run over whole records, stay
numpy.

Importing this module imports numba and loads the compiled steps from numba's cache
(compiling them on the first use after an install): the modules that need them import
it when a stream first steps a block alone, so that commands that never do (``dpfdi
diagnose``) do not pay for it.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["block_row", "drift_update", "filter_update", "gradient_mean", "predict"]

FloatArray = NDArray[np.float64]


@njit(cache=True)
def drift_update(
    numerators: FloatArray, steps: FloatArray, positions: NDArray[np.int64],
    twice: FloatArray, denominators: FloatArray, usable: int, value: float,
) -> tuple[float, int, float]:  # pragma: no cover - compiled
    """One value into the drift GLR's numerators ``N'_l = l·x + N_(l-1)`` (in place);
    the largest ratio ``N_L²/(2·D_L)`` over the first ``usable`` lengths, its index
    (the first of equal ones; a NaN ratio wins, as with ``argmax``) and its rate
    ``N_L/D_L``."""
    for k in range(numerators.shape[0] - 1, 0, -1):
        numerators[k] = numerators[k - 1] + value * steps[k]
    numerators[0] = value
    best = -np.inf
    at = 0
    for k in range(usable):
        numerator = numerators[positions[k]]
        ratio = numerator * numerator / twice[k]
        if ratio != ratio:  # NaN
            best, at = ratio, k
            break
        if ratio > best:
            best, at = ratio, k
    return best, at, numerators[positions[at]] / denominators[at]


_LARGEST = np.finfo(np.float64).max


@njit(cache=True, inline="always")
def _clean(value: float) -> float:  # pragma: no cover - compiled
    """``np.nan_to_num`` of one value: NaN as 0, an infinity as the largest float."""
    if value != value:
        return 0.0
    if value == np.inf:
        return _LARGEST
    if value == -np.inf:
        return -_LARGEST
    return value


@njit(cache=True)
def block_row(
    normaliser: FloatArray, sensitivities: FloatArray, starts: NDArray[np.int64],
    columns: NDArray[np.int64], entries: FloatArray, block: int, lags: int, margin: int,
) -> FloatArray:  # pragma: no cover - compiled
    """The covariance row of the last block (:func:`~dpfdi.detect.last_block.last_row`)
    from the normaliser of its ``block + 2·margin`` samples and the sensitivities A, C, D
    (3, ``block + margin``) from ``margin`` before its start to its end; the plan's
    matrix by its rows' nonzero entries (``starts``, ``columns``, ``entries``: nine in ten
    of its entries are zeros)."""
    size = normaliser.shape[0]
    scaled = np.empty(size)
    for i in range(size):
        scaled[i] = _clean(normaliser[i]) / block
    spread = np.zeros(starts.shape[0] - 1)
    for r in range(spread.shape[0]):
        total = 0.0
        for k in range(starts[r], starts[r + 1]):
            total += entries[k] * scaled[columns[k]]
        spread[r] = total
    known = size - margin
    held = np.empty((3, size))
    for r in range(3):
        for i in range(known):
            held[r, i] = _clean(sensitivities[r, i])
        for i in range(known, size):
            held[r, i] = held[r, known - 1]
    mixed = np.empty(2 * size)
    for r in range(2):
        for i in range(size):
            k = r * size + i
            mixed[k] = held[r, i] * spread[k] + held[r + 1, i] * spread[2 * size + k]
    row = np.zeros(lags + 1)
    for k in range(2 * size):
        weight = mixed[k]
        base = 4 * size + k * (lags + 1)
        for lag in range(lags + 1):
            row[lag] += weight * spread[base + lag]
    return row


@njit(cache=True)
def gradient_mean(normaliser: FloatArray, gradient: FloatArray) -> FloatArray:  # pragma: no cover
    """``d̄`` of a block: the mean of ``w·d`` over its samples (``normaliser`` (block,),
    ``gradient`` (block, parameters))."""
    block = normaliser.shape[0]
    scaled = np.empty(block)
    for i in range(block):
        scaled[i] = _clean(normaliser[i]) / block
    clean = np.empty(gradient.shape)
    for i in range(block):
        for j in range(gradient.shape[1]):
            clean[i, j] = _clean(gradient[i, j])
    return scaled @ clean


@njit(cache=True)
def predict(
    rows: FloatArray, means: FloatArray, extra: FloatArray
) -> tuple[float, FloatArray]:  # pragma: no cover - compiled
    """Stage 1 of the last of ``order + 1`` blocks and ``extra``'s last row through the
    same predictor (:func:`~dpfdi.detect.last_block.predict_last`; NaNs when a mean is
    missing or the covariance is degenerate)."""
    size = rows.shape[0]
    order = size - 1
    width = extra.shape[1]
    sigma = np.empty((size, size))
    finite = True
    for i in range(size):
        if not np.isfinite(means[i]):
            finite = False
        for j in range(size):
            value = rows[order - min(i, j), abs(i - j)]
            sigma[i, j] = value
            if not np.isfinite(value):
                finite = False
    if not (sigma[0, 0] > 0.0 and finite):
        return np.nan, np.full(width, np.nan)
    ridged = sigma[1:, 1:].copy()
    cross = sigma[1:, 0].copy()
    ridge = 1e-12 * np.trace(ridged)
    for i in range(order):
        ridged[i, i] += ridge
    phi = np.linalg.solve(ridged, cross)
    variance = sigma[0, 0] - phi @ cross
    if not variance > 1e-12 * sigma[0, 0]:
        return np.nan, np.full(width, np.nan)
    spread = np.sqrt(variance)
    earlier = means[order - 1 :: -1].copy()
    stage = (means[order] - phi @ earlier) / spread
    regressor = (extra[order] - phi @ np.ascontiguousarray(extra[order - 1 :: -1])) / spread
    return stage, regressor


@njit(cache=True)
def filter_update(
    value: float, h: FloatArray, information: FloatArray, vector: FloatArray
) -> tuple[float, FloatArray, FloatArray]:  # pragma: no cover - compiled
    """The parameter filter's innovation of one block and its memory after it
    (:func:`~dpfdi.detect.last_block.filter_step`, the prior given)."""
    size = h.shape[0]
    finite = np.isfinite(value)
    for i in range(size):
        if not np.isfinite(h[i]):
            finite = False
    if not finite:
        return np.nan, information.copy(), vector.copy()
    sides = np.empty((size, 2))
    sides[:, 0] = vector
    sides[:, 1] = h
    solved = np.linalg.solve(information, sides)
    innovation = float((value - h @ np.ascontiguousarray(solved[:, 0])) / np.sqrt(
        1.0 + h @ np.ascontiguousarray(solved[:, 1])))
    return innovation, information + np.outer(h, h), vector + h * value


def warm() -> None:
    """Compile every step now (or load it from numba's cache): an install runs this, so
    that no run waits for the compiler at its first block."""
    numerators, steps = np.zeros(8), np.arange(1.0, 9.0)
    positions = np.arange(4, 8, dtype=np.int64)
    drift_update(numerators, steps, positions, np.ones(4), np.ones(4), 4, 0.5)
    size, lags = 4, 1  # a block of 2 samples and a margin of 1: 4·4 + 2·4·2 plan rows
    starts = np.zeros(4 * size + 2 * size * (lags + 1) + 1, dtype=np.int64)
    block_row(np.ones(size), np.ones((3, 3)), starts, np.zeros(0, dtype=np.int64),
              np.zeros(0), 2, lags, 1)
    gradient_mean(np.ones(2), np.ones((2, 3)))
    rows = np.eye(3) + 2.0
    predict(rows, np.ones(3), np.ones((3, 2)))
    filter_update(0.5, np.ones(2), np.eye(2), np.zeros(2))
