"""The monitor over a replay's announced samples at once, up to the first evidence.

Most samples of a recording raise nothing: every test moves a little and none alarms.
Once a replay has announced its next samples (:meth:`Monitor.expect
<dpfdi.supervisor.monitor.Monitor.expect>`), the monitor plans them all in arrays — the
range checks, the freeze tests, the twins' streams and the frames of the group pairs
(:mod:`~dpfdi.supervisor.stream_plan`) — and finds the first sample at which any test
would raise evidence. The samples before it are then only counted as they are pushed;
what the supervisor reads meanwhile (whether a fault is suspected, each test's level for
the historian) comes from the plan's level of every test after every sample, and
anything else first makes the plan the monitor's memory at the sample reached. The
sample of the evidence is processed one by one, exactly as without a plan, so every
event is raised by the same code at the same sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.supervisor.stream_plan import FramePlan, StreamPlan, clone, plan, push_frames

__all__ = ["QuietSpan", "apply_span", "plan_span"]

#: Samples of a span while a pair's stage 1 is not prepared (before its window is full).
UNPREPARED_SPAN = 200

FloatArray = NDArray[np.float64]


@dataclass
class QuietSpan:
    """The next ``stop`` samples planned (the sample after them may raise evidence).
    ``peak``: after each sample, the largest level of the tests only a sensor fault fails;
    ``table``: every planned stream's levels after each sample, a row per stream and test,
    ``rows`` giving each stream's first row (one look-up gives every level at a sample)."""

    stop: int
    data: FloatArray
    times: list[float]
    streams: dict[int, tuple[Any, StreamPlan | FramePlan]]
    frames: list[tuple[int, int]]
    peak: FloatArray
    table: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    rows: dict[int, int] = field(default_factory=dict)
    #: Whether a test had alarmed before the span (none alarms within it).
    latched: bool = False
    #: The frames' inputs as one (None: no frame completes in the span).
    joined: Any = None


def plan_span(monitor: Any, stop: int | None = None) -> QuietSpan | None:
    """Plan the announced samples from the monitor's next one (the first ``stop`` of
    them); None when they need the sample-by-sample path (the first frames of a record,
    a frame not announced). A pair whose stage 1 is not prepared (its first blocks) is
    pushed frame by frame on a copy of its memory."""
    lookahead = monitor.ahead.lookahead
    offset = monitor.count - lookahead.anchor
    raw = lookahead.array(monitor.devices)[offset:]
    times = lookahead.times[offset:]
    total = len(raw) if stop is None else stop
    raw, times = raw[:total], times[:total]
    if total == 0:
        return None
    first_evidence = total
    streams: dict[int, tuple[Any, StreamPlan | FramePlan]] = {}
    tested = [pair for pair in monitor.pairs if pair not in monitor._paused]
    if monitor.processed < monitor.delay or monitor._announced_frame(monitor.processed) is None:
        return None  # the record's first frame, or the next one not announced
    for pair in tested:  # announced now: their stage 1 prepared, if it can be
        monitor.pairs[pair].prepare_announced()
    if any(monitor.pairs[pair].whitener.noise == "kernels" and not monitor.pairs[pair]._prepared
           for pair in tested):
        # A stream's first blocks, frame by frame: a short span, then its stage 1 again.
        total = min(total, UNPREPARED_SPAN)
        raw, times = raw[:total], times[:total]
    frames = _frames(monitor, total)
    if frames is None:
        return None
    data = raw.copy()
    planned: StreamPlan | FramePlan | None
    for k, (device, check, freeze) in enumerate(monitor._device_tests):
        column = data[:, k]
        finite = np.isfinite(column)
        if check is not None:
            outside = finite & ~((check.low <= column) & (column <= check.high))
            if outside.any():
                if device not in monitor.out_of_range:
                    first_evidence = min(first_evidence, int(np.argmax(outside)))
                column[outside] = math.nan
                finite &= ~outside
        if device not in monitor.frozen:
            seen = np.flatnonzero(finite)
            counts = clone(freeze).run(column[seen])
            alarmed = np.flatnonzero(counts >= freeze.repeats)
            if alarmed.size:
                first_evidence = min(first_evidence, int(seen[alarmed[0]]))
    for _, first, second, spread, stream in monitor._twin_plan():
        a, b = data[:, first], data[:, second]
        ok = np.isfinite(a) & np.isfinite(b)
        z = np.where(ok, (a - b) / spread, 0.0)
        planned = plan(stream, z, ok)
        if planned is None:
            return None
        streams[id(stream)] = (stream, planned)
        if planned.alarm is not None:
            first_evidence = min(first_evidence, int(planned.ends[planned.alarm]))
    # The pairs' frames up to the samples' first evidence: past it, the span is planned
    # again to the first evidence of all.
    used = [first for at, first in frames if at < first_evidence]
    joined = lookahead.joined(used) if used else None
    for pair in tested:
        stream = monitor.pairs[pair]
        if stream.whitener.noise == "kernels" and not stream._prepared:
            # Stage 1 not prepared (the stream's first blocks): frame by frame, on a copy.
            planned = push_frames(stream, [lookahead.piece(first).pairs[pair]
                                           for first in used], monitor.frame_size)
        elif joined is not None:
            z, ok, weights = joined.pairs[pair]
            planned = plan(stream, z, ok, weights)
        else:
            planned = plan(stream, np.zeros(0), np.zeros(0, dtype=bool))
        if planned is None:
            return None
        streams[id(stream)] = (stream, planned)
        if planned.alarm is not None:
            frame = int(planned.ends[planned.alarm]) // monitor.frame_size
            first_evidence = min(first_evidence, frames[frame][0])
    if first_evidence < total:
        return plan_span(monitor, first_evidence) if first_evidence else QuietSpan(
            0, data[:0], [], {}, [], np.zeros(0))
    span = QuietSpan(total, data, list(times), streams, frames, np.zeros(total),
                     joined=joined)
    _trace(monitor, span)
    span.latched = bool(monitor.frozen or monitor.out_of_range) or any(
        stream.alarm is not None for stream in (*monitor.pairs.values(),
                                                *monitor.twins.values()))
    return span


def _frames(monitor: Any, total: int) -> list[tuple[int, int]] | None:
    """The frames completed by the next ``total`` samples: (sample offset at which each
    completes, its first centre); None when one is not announced or has no full window."""
    size = monitor.frame_size
    lookahead = monitor.ahead.lookahead
    out = []
    first = monitor.processed
    while first + size - 1 + monitor.delay - monitor.count < total:
        if first < monitor.delay or not lookahead.has(first):
            return None  # a frame at the record's start (no full window), or not announced
        out.append((first + size - 1 + monitor.delay - monitor.count, first))
        first += size
    return out


def _trace(monitor: Any, span: QuietSpan) -> None:
    """Each stream's levels after every sample, and the sensor-only tests' peak."""
    total = span.stop
    samples = np.arange(total)
    completions = np.array([at for at, _ in span.frames], dtype=np.int64)
    size = monitor.frame_size
    twins = {id(s) for s in monitor.twins.values()}
    levels_of: dict[int, FloatArray] = {}
    for key, (stream, planned) in span.streams.items():
        ends = planned.ends
        if key not in twins:  # a pair's blocks end with the frame that completes them
            ends = completions[ends // size] if len(ends) else ends
        current = np.array([[stream.ratios[name]] for name in stream.tests])
        if not len(ends):
            levels_of[key] = np.repeat(current, total, axis=1)
            continue
        last = np.searchsorted(ends, samples, side="right") - 1
        held = planned.levels[:, np.maximum(last, 0)]
        levels_of[key] = np.where(last >= 0, held, current)
    if levels_of:
        span.table = np.vstack(list(levels_of.values()))
        starts = np.cumsum([0, *(len(levels) for levels in levels_of.values())])
        span.rows = dict(zip(levels_of, starts.tolist(), strict=False))
    peak = np.zeros(total)
    for stream in monitor._sensor_only:
        levels = levels_of.get(id(stream))
        if levels is None:  # not tested now: its levels stay
            levels = np.full((1, total), max(stream.ratios.values()))
        peak = np.maximum(peak, levels.max(axis=0))
    span.peak = peak


def apply_span(monitor: Any, span: QuietSpan, pushed: int) -> None:
    """Make the monitor's memory what it is after ``pushed`` of the planned samples."""
    if pushed == 0:
        return
    if pushed < span.stop:
        shorter = plan_span(monitor, pushed)
        if shorter is None or shorter.stop != pushed:
            raise ValueError("a quiet span's prefix does not plan as the span did")
        span = shorter
    data = span.data
    for k, (_, check, freeze) in enumerate(monitor._device_tests):
        column = data[:, k]
        finite = np.isfinite(column)
        raw = monitor.ahead.lookahead.array(monitor.devices)[
            monitor.count - monitor.ahead.lookahead.anchor:][:pushed, k]
        if check is not None and np.isfinite(raw).any():
            check.run(raw[np.isfinite(raw)])
        freeze.run(column[finite])
    for stream, planned in span.streams.values():
        planned.apply(stream)
    for pair, stream in monitor.pairs.items():  # those pushed frame by frame took theirs
        frame_by_frame = isinstance(span.streams.get(id(stream), (None, None))[1], FramePlan)
        if pair not in monitor._paused and not frame_by_frame:
            stream.consume_announced(len(span.frames))
    if monitor.sets is not None and span.joined is not None:
        monitor.set_blocks.accumulate_frames([(span.joined.values, span.joined.group_ok)],
                                             monitor.processed)
    monitor.processed += monitor.frame_size * len(span.frames)
    keep = monitor._buffer.maxlen or 0
    for t, row in zip(span.times[-keep:], data[-keep:].tolist(), strict=True):
        monitor._buffer.append((t, tuple(row)))
    monitor.count += pushed
