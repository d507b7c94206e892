"""The samples a replay will push next, and the group functions evaluated over them at once.

A recording is read ahead of the supervisor: :meth:`Monitor.expect
<dpfdi.supervisor.monitor.Monitor.expect>` receives the next samples, and the group
functions and normalised pair residuals of all their frames are evaluated in one call
instead of one call a frame (most of a frame's cost is the calls, not the arithmetic).
The frames' windows are evaluated as one batch (windows × samples), each as it is
evaluated alone — the filters pad each window's ends with copies of its first and last
reading, and a function whose variance is propagated numerically draws the same noise
for every window — so its numbers are the frame's own, edge effects of its window
included, to rounding. Each frame still reaches the tests when its last
sample arrives, as on line: the tests, their alarms and the scheduler see the same
numbers at the same samples. A sample that is not the one announced (a gap the
scheduler fills, a rejected time) or a new model ends the look-ahead, and frames are
evaluated one by one again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from operator import is_, itemgetter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import NoiseWeights
from dpfdi.detect.range import RangeCheck
from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.redundancy.system import System
from dpfdi.rules.residuals import normalised_pair
from dpfdi.sources.blocks import ReadingTable
from dpfdi.supervisor.prepared import Piece

__all__ = ["FrameInputs", "FramePieces", "Lookahead", "frame_inputs"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FrameInputs:
    """What the tests need of samples ``start`` to ``stop - 1`` (the centres evaluated)."""

    times: FloatArray
    #: Each group's function value, shape (groups, samples).
    values: FloatArray
    #: Per group: whether no reading is missing within the filter's reach.
    group_ok: list[NDArray[np.bool_]]
    #: Per pair: the normalised residual, whether both groups are valid, and its noise
    #: weights (None without them).
    pairs: dict[tuple[int, int], Piece]

    def piece(self, start: int, stop: int) -> FrameInputs:
        """Centres ``start`` to ``stop - 1`` of these."""
        return FrameInputs(
            self.times[start:stop], self.values[:, start:stop],
            [ok[start:stop] for ok in self.group_ok],
            {pair: (z[start:stop], ok[start:stop], None if w is None else w.piece(start, stop))
             for pair, (z, ok, w) in self.pairs.items()},
        )

    def take(self, index: NDArray[np.int64]) -> FrameInputs:
        """The centres at ``index``, in its order."""
        return FrameInputs(
            self.times[index], self.values[:, index], [ok[index] for ok in self.group_ok],
            {pair: (z[index], ok[index], None if w is None else w.take(index))
             for pair, (z, ok, w) in self.pairs.items()},
        )


class FramePieces(Sequence[Piece]):
    """What one pair's stream receives from consecutive frames, each push made when it is
    asked for (:meth:`joined`: all of them from one on, as one push)."""

    def __init__(self, lookahead: Lookahead, pair: tuple[int, int], firsts: list[int]) -> None:
        self._lookahead, self._pair, self._firsts = lookahead, pair, firsts

    def __len__(self) -> int:
        return len(self._firsts)

    def __getitem__(self, k: Any) -> Any:
        if isinstance(k, slice):
            return [self[i] for i in range(len(self))[k]]
        return self._lookahead.piece(self._firsts[k]).pairs[self._pair]

    def joined(self, start: int) -> Piece:
        """The pushes from the ``start``-th on, as one."""
        return self._lookahead.joined(self._firsts[start:]).pairs[self._pair]


@lru_cache(maxsize=16)
def _everywhere(count: int) -> NDArray[np.bool_]:
    """``count`` valid centres (read-only: every frame of that size shares it)."""
    valid = np.ones(count, dtype=bool)
    valid.setflags(write=False)
    return valid


def frame_inputs(
    times: FloatArray, data: FloatArray, model: IdentifiedModel, system: System,
    pairs: Sequence[tuple[int, int]], delay: int,
) -> FrameInputs:
    """The tests' inputs at every centre of ``data`` (samples × instruments, NaN: no
    reading) with ``delay`` samples on both sides: ``len(data) - 2·delay`` centres.

    ``times`` (windows × samples) and ``data`` (windows × samples × instruments) give a
    batch of windows instead, each evaluated as it is alone; their centres follow each
    other in window order.
    """
    devices = system.instruments
    missing = ~np.isfinite(data)
    absent = bool(missing.any())
    cleaned = np.nan_to_num(data) if absent else data
    columns = cleaned.transpose(cleaned.ndim - 1, *range(cleaned.ndim - 1))  # by instrument
    table = {"time": times, **{d: columns[k] for k, d in enumerate(devices)}}
    outputs = evaluate_groups(table, model, system)
    samples = times.shape[-1]
    centres = samples - 2 * delay
    flat = (*times.shape[:-1], centres)
    if absent:
        group_ok = []
        for group in system.groups:
            read = [devices.index(d) for d in group.devices]
            bad = missing[..., read].any(axis=-1)
            near = np.lib.stride_tricks.sliding_window_view(bad, 2 * delay + 1, axis=-1)
            group_ok.append(~near.any(axis=-1).reshape(-1))
    else:  # every reading present: every group valid at every centre
        group_ok = [_everywhere(math.prod(flat))] * len(system.groups)

    def inner(series: FloatArray) -> FloatArray:
        """The centres of every window, one after the other (time along the last axis)."""
        return series[..., delay : samples - delay].reshape(*series.shape[: -times.ndim], -1)

    def inner_rows(series: FloatArray) -> FloatArray:
        """:func:`inner` of a series whose time is the second-to-last axis (a row per
        sample)."""
        return series[..., delay : samples - delay, :].reshape(-1, series.shape[-1])

    names = outputs.names
    evaluated = {}
    for i, j in pairs:
        scale = model.pair(names[i], names[j]).scale
        normalised, weights = normalised_pair(outputs, model, i, j, scale)
        if weights is not None:
            gradient = weights.gradient
            weights = NoiseWeights(
                inner(weights.normaliser), inner(weights.smooth), inner(weights.cross),
                inner(weights.derivative), weights.smoother,
                None if gradient is None else inner_rows(gradient),
                weights.covariance)
        evaluated[(i, j)] = (inner(normalised), group_ok[i] & group_ok[j], weights)
    return FrameInputs(inner(times), inner(outputs.values), group_ok, evaluated)


class Lookahead:
    """Announced samples from global sample index ``anchor`` on, after the ``before``
    samples already pushed (as the monitor keeps them: range failures as NaN); frames of
    ``size`` centres start at ``processed`` and every ``size`` samples after it."""

    def __init__(
        self, anchor: int, before: Sequence[tuple[float, tuple[float, ...]]],
        times: Sequence[float], readings: Sequence[Mapping[str, float]],
        model: IdentifiedModel, processed: int, size: int,
    ) -> None:
        self.anchor = anchor
        self.model = model
        self._before = list(before)
        self._times = list(times)
        #: A recording's table stays one (its mappings made only for samples stepped alone).
        self._readings = readings if isinstance(readings, ReadingTable) else list(readings)
        self._processed = processed
        self._size = size
        #: The evaluated centres of every frame (None: not yet evaluated), each frame's
        #: first centre in them, and the frames asked for one by one.
        self._inputs: FrameInputs | None = None
        self._offsets: dict[int, int] = {}
        self._frames: dict[int, FrameInputs] = {}
        self._joined: tuple[int, list[int], FrameInputs] | None = None
        self._start = anchor - len(self._before)  # global index of the first known sample
        self._array: FloatArray | None = None

    @property
    def times(self) -> list[float]:
        """The announced samples' times."""
        return self._times

    def array(self, devices: Sequence[str]) -> FloatArray:
        """The announced readings, samples × ``devices`` (NaN: no reading), computed once."""
        if self._array is None and isinstance(self._readings, ReadingTable):
            self._array = self._readings.array(devices)
        if self._array is None:
            try:  # every reading names every instrument (a recording's rows)
                pick = itemgetter(*devices)
                announced = np.array([pick(reading) for reading in self._readings],
                                     dtype=float)
            except KeyError:  # some readings lack an instrument: no reading of it
                nan = math.nan
                announced = np.array([[reading.get(device, nan) for device in devices]
                                      for reading in self._readings], dtype=float)
            self._array = announced.reshape(len(self._readings), len(devices))
        return self._array

    @property
    def evaluated(self) -> bool:
        """Whether the frames are evaluated (at the first one asked for)."""
        return self._inputs is not None

    def announced(self, index: int, time: float, reading: Mapping[str, float]) -> bool:
        """Whether the sample pushed as global ``index`` is the one announced."""
        k = index - self.anchor
        return 0 <= k < len(self._times) and self._readings[k] is reading and (
            self._times[k] == time)

    def announced_run(self, index: int, times: Sequence[float],
                      readings: Sequence[Mapping[str, float]]) -> bool:
        """Whether the samples pushed from global ``index`` on are the ones announced."""
        k = index - self.anchor
        stop = k + len(times)
        if not (0 <= k and stop <= len(self._times) and self._times[k:stop] == list(times)):
            return False
        announced = self._readings[k:stop]
        if isinstance(announced, ReadingTable) and announced.same(readings):
            return True  # the very samples of the recording's table
        return all(map(is_, announced, readings))

    def frame(
        self, first: int, delay: int, model: IdentifiedModel, system: System,
        ranges: Mapping[str, RangeCheck], pairs: Sequence[tuple[int, int]],
    ) -> FrameInputs | None:
        """The inputs of the frame whose first centre is ``first``, or None when its
        window reaches beyond the announced samples (or the model changed)."""
        if model is not self.model:
            return None
        if self._inputs is None:
            self._evaluate(system, ranges, pairs, delay)
        return self.piece(first) if first in self._offsets else None

    def piece(self, first: int) -> FrameInputs:
        """The evaluated frame of first centre ``first`` (the same object at every call)."""
        frame = self._frames.get(first)
        if frame is None:
            assert self._inputs is not None
            offset = self._offsets[first]
            frame = self._frames[first] = self._inputs.piece(offset, offset + self._size)
        return frame

    def has(self, first: int) -> bool:
        """Whether the frame of first centre ``first`` is evaluated."""
        return first in self._offsets

    def following(self, first: int) -> list[int]:
        """The first centres of the evaluated frames from ``first`` on, in order."""
        return [k for k in self._offsets if k >= first]

    def joined(self, firsts: Sequence[int]) -> FrameInputs:
        """The centres of these consecutive frames, in their order, as one (gathered once
        from the first on: a span planned again to a shorter stop takes a part of it)."""
        assert self._inputs is not None
        cached = self._joined
        if cached is None or cached[0] != firsts[0] or len(cached[1]) < len(firsts):
            following = self.following(firsts[0])
            starts = np.array([self._offsets[k] for k in following], dtype=np.int64)
            index = (starts[:, None] + np.arange(self._size)[None, :]).ravel()
            cached = self._joined = (firsts[0], following, self._inputs.take(index))
        if list(cached[1][: len(firsts)]) != list(firsts):
            raise ValueError("joined frames must be consecutive from the first")
        return cached[2].piece(0, len(firsts) * self._size)

    def _evaluate(
        self, system: System, ranges: Mapping[str, RangeCheck],
        pairs: Sequence[tuple[int, int]], delay: int,
    ) -> None:
        devices = system.instruments
        nan = math.nan
        announced = self.array(devices).copy()
        for k, device in enumerate(devices):
            check = ranges.get(device)
            if check is not None:  # as the monitor takes a reading outside its range
                column = announced[:, k]
                inside = (check.low <= column) & (column <= check.high)
                column[np.isfinite(column) & ~inside] = nan
        before = np.array([values for _, values in self._before], dtype=float)
        data = np.concatenate([before.reshape(len(self._before), len(devices)), announced])
        times = np.array([t for t, _ in self._before] + self._times, dtype=float)
        size = self._size
        window = size + 2 * delay
        starts = [first - delay - self._start
                  for first in range(self._processed, self._start + len(times), size)]
        starts = [low for low in starts if low >= 0 and low + window <= len(times)]
        if not starts:  # no frame's window is announced whole
            self._inputs = FrameInputs(np.zeros(0), np.zeros((0, 0)), [], {})
            return
        # Every frame's window, evaluated together as each is alone.
        layout = np.asarray(starts)[:, None] + np.arange(window)[None, :]
        self._inputs = frame_inputs(times[layout], data[layout], self.model, system, pairs,
                                    delay)
        # Frame k's centres follow those of the frames before it.
        self._offsets = {low + delay + self._start: k * size for k, low in enumerate(starts)}
