"""Many samples of one residual stream at once, for a replay read ahead.

:meth:`ResidualStream.push <dpfdi.supervisor.streams.ResidualStream.push>` runs the
three sequential tests block by block in Python. Over samples known in advance the
same numbers come from arrays: the block sums in the order the stream adds them, stage 1
(a scale, or the announced blocks' prepared values), stage 2's AR prediction term by
term, and each test's vectorised ``run`` from its memory (the batch diagnosis's
recursions, equal to the block-by-block ones to rounding). :func:`plan` computes all
that on copies of the tests, with the first block at which a test would alarm and each
test's level after every block; :meth:`StreamPlan.apply` makes it the stream's memory.
A plan is refused (None) where the block-by-block path must decide: a block whose stage 1
was not prepared, or weights of another model.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import NoiseWeights, covariance_root
from dpfdi.supervisor.prepared import block_means

__all__ = ["FramePlan", "StreamPlan", "clone", "plan", "push_frames"]

FloatArray = NDArray[np.float64]


@dataclass
class StreamPlan:
    """The stream's memory after ``count`` samples, and what happened on the way.

    ``ends``: the sample offset (into the planned samples) at which each block ended;
    ``levels``: each test's statistic over its threshold after each block (tests × blocks);
    ``alarm``: the block (index into ``ends``) at which a test would first alarm, or None.
    """

    count: int
    ends: NDArray[np.int64]
    levels: FloatArray
    alarm: int | None
    tests: dict[str, Any]
    ratios: dict[str, float]
    since_zero: dict[str, int]
    history: list[float]
    total: float
    valid: bool
    weights: NoiseWeights | None
    used: list[int]

    def apply(self, stream: Any) -> None:
        """Make this the stream's memory (its tests are the plan's)."""
        stream.tests = self.tests
        stream._plan = [(name, test, stream._thresholds[name], name in ("mean", "variance"))
                        for name, test in self.tests.items()]
        stream.ratios = dict(self.ratios)
        stream.peak = max(self.ratios.values(), default=0.0)
        stream._since_zero = dict(self.since_zero)
        stream._history.clear()
        stream._history.extend(self.history)
        stream.index += self.count
        stream._sum, stream._valid = self.total, self.valid
        if stream.whitener.noise == "kernels":
            _apply_kernels(self, stream)


@dataclass
class FramePlan:
    """A stream pushed frame by frame on a copy of its memory (its stage 1 not prepared):
    ``ends`` and ``alarm`` as :class:`StreamPlan`'s, a frame's last sample for a block."""

    ends: NDArray[np.int64]
    levels: FloatArray
    alarm: int | None
    copy: Any

    def apply(self, stream: Any) -> None:
        """Make the copy's memory the stream's."""
        vars(stream).update(vars(self.copy))


def push_frames(stream: Any, pieces: list[Any], size: int) -> FramePlan:
    """Push ``pieces`` (one frame of ``size`` samples each) into a copy of ``stream``, as
    the monitor pushes them, up to the first that alarms."""
    shared = (stream.whitener, stream._smoother, stream._covariance, stream._announced)
    twin = copy.deepcopy(stream, {id(item): item for item in shared if item is not None})
    levels, alarm = [], None
    for k, (values, valid, weights) in enumerate(pieces):
        raised = twin.push(values, valid, weights)
        levels.append([twin.ratios[name] for name in twin.tests])
        if raised is not None:
            alarm = k
            break
    ends = (np.arange(len(levels), dtype=np.int64) + 1) * size - 1
    table = np.array(levels, dtype=float).reshape(len(levels), len(stream.tests)).T
    return FramePlan(ends, table, alarm, twin)


def plan(stream: Any, values: FloatArray, valid: NDArray[np.bool_],
         weights: NoiseWeights | None = None) -> StreamPlan | None:
    """Plan ``values`` (their validity, and noise weights for kernel stage 1) through
    ``stream``; None when the block-by-block path is needed."""
    whitener = stream.whitener
    block = whitener.block
    count = len(values)
    stops, listed, total, ok = block_means(np.asarray(values, dtype=float),
                                           np.asarray(valid, dtype=bool), block, stream.index,
                                           stream._sum, stream._valid)
    ends = np.array(stops, dtype=np.int64) - stream.index
    blocks = len(ends)
    means = np.array(listed, dtype=float)
    noise = whitener.noise
    used: list[int] = []
    if noise == "white":
        stage = means * stream._white_scale
    elif noise == "kernels":
        stage = _prepared_stage(stream, means, ends, used)
        if stage is None:
            return None
    else:
        stage = means
    innovations, history = _stage_two(stream, stage)
    bad = ~np.isfinite(innovations)
    entered = np.where(bad, 0.0, innovations)
    tests = {name: clone(test) for name, test in stream.tests.items()}
    levels = np.zeros((len(tests), blocks))
    alarm = None
    since_zero = dict(stream._since_zero)
    for row, (name, test) in enumerate(tests.items()):
        threshold = stream._thresholds[name]
        statistics = np.asarray(test.run(entered), dtype=float) if blocks else np.zeros(0)
        crossed = np.flatnonzero((statistics >= threshold) & ~bad)
        if crossed.size and stream.alarm is None and (alarm is None or crossed[0] < alarm):
            alarm = int(crossed[0])
        levels[row] = np.where(bad, 0.0, statistics / threshold)
        if name in since_zero and blocks:
            reset = np.flatnonzero(bad | (statistics <= 0))
            since_zero[name] = (since_zero[name] + blocks if not reset.size
                                else blocks - 1 - int(reset[-1]))
    ratios = (dict(stream.ratios) if not blocks else
              {name: float(levels[row, -1]) for row, name in enumerate(tests)})
    return StreamPlan(count, ends - 1, levels, alarm, tests, ratios, since_zero, history,
                      float(total), ok, weights, used)


def clone(test: Any) -> Any:
    """A sequential test with its own copy of ``test``'s memory."""
    return test.copy()


def _stage_two(stream: Any, stage: FloatArray) -> tuple[FloatArray, list[float]]:
    """Stage 2's innovations of the blocks' stage 1, and the stream's lags after them."""
    whitener = stream.whitener
    coefficients = whitener.coefficients
    if not coefficients:
        return stage / whitener.innovation, list(stream._history)
    known = list(stream._history)
    extended = np.concatenate([np.array(known, dtype=float), stage])
    start = len(known)
    blocks = len(stage)
    order = len(coefficients)
    prediction = np.zeros(blocks)
    complete = np.ones(blocks, dtype=bool)
    position = np.arange(start, start + blocks)
    for k, c in enumerate(coefficients):
        at = position - 1 - k
        lag = np.where(at >= 0, extended[np.maximum(at, 0)], math.nan)
        complete &= np.isfinite(lag)
        prediction = c * lag if k == 0 else prediction + c * lag
    innovations = np.where(np.isfinite(stage) & complete & (position >= order),
                           (stage - prediction) / whitener.innovation, math.nan)
    keep = stream._history.maxlen
    return innovations, extended[-keep:].tolist() if keep else []


def _prepared_stage(stream: Any, means: FloatArray, ends: NDArray[np.int64],
                    used: list[int]) -> FloatArray | None:
    """Kernel stage 1 of each block from the announced blocks' prepared values."""
    if not stream._prepared:
        return None
    indices = (stream.index + ends).tolist()
    stages = stream._prepared.stages(indices, means.tolist())
    if stages is None:
        return None
    used.extend(indices)
    return np.array(stages, dtype=float)


def _apply_kernels(done: StreamPlan, stream: Any) -> None:
    """Kernel stage 1's memory after the planned blocks, as block by block."""
    if done.weights is not None and done.count:
        stream._remember(done.weights, done.count)
    kept, last = stream._prepared.consume(done.used) if done.used else ([], None)
    for block in kept:  # the stream keeps the last rows, means and gradients
        stream._rows.append(block.row)
        stream._means.append(block.mean)
        stream._gradients.append(block.gradient)
    if last is not None:
        stream._information, stream._vector = last.information, last.vector
    if done.used and stream._root is None and stream._covariance is not None:
        stream._root = covariance_root(stream._covariance)
