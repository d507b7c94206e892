"""A monitor's announced samples, and the span planned over them.

A replay read ahead announces its next samples (:class:`~dpfdi.supervisor.lookahead.
Lookahead`); :class:`Ahead` plans them (:func:`~dpfdi.supervisor.quiet.plan_span`) at
the first push, counts the samples of the span as they are pushed or taken at once
(:meth:`take`), answers what the supervisor reads meanwhile from the plan's levels, and
makes the plan the monitor's memory when anything else is read (:meth:`settle`). A plan
refused (the record's first frames, a frame not announced) is tried again a frame later,
then less and less often; a span read before its end leaves the samples after it to the
sample-by-sample path for a while.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from dpfdi.supervisor.lookahead import Lookahead
from dpfdi.supervisor.quiet import QuietSpan, apply_span, plan_span

__all__ = ["Ahead"]

#: Samples tested one by one after a planned span was read before its end (in frames).
REPLAN_FRAMES = 5

#: Plans tried a frame apart before they are tried less and less often.
EAGER_PLANS = 40


class Ahead:
    """The announced samples of ``monitor`` and its planned span."""

    def __init__(self, monitor: Any) -> None:
        self.monitor = monitor
        self.lookahead: Lookahead | None = None
        self.span: QuietSpan | None = None
        #: Samples of the span pushed so far, the count before which no plan is tried
        #: again, and the plans refused since the announcement.
        self.pushed = 0
        self._after = -1
        self._refusals = 0

    def expect(self, times: Sequence[float], readings: Sequence[Mapping[str, float]]) -> None:
        """Announce the next samples (the very reading mappings a replay will push)."""
        self.settle()
        monitor = self.monitor
        self.lookahead = Lookahead(monitor.count, list(monitor._buffer), times, readings,
                                   monitor.model, monitor.processed, monitor.frame_size)
        self._after, self._refusals = -1, 0

    def drop(self) -> None:
        """Forget the announcement and the plan (a restored memory)."""
        self.lookahead, self.span, self.pushed = None, None, 0

    def settle(self) -> None:
        """Make a planned span the monitor's memory at the sample reached. Read while a
        fault is being decided (the matrix at every sample), the samples are then tested
        one by one for a while rather than planned anew at each."""
        span, self.span = self.span, None
        if span is not None:
            pushed, self.pushed = self.pushed, 0
            apply_span(self.monitor, span, pushed)
            self._after = self.monitor.count + REPLAN_FRAMES * self.monitor.frame_size

    def quietly(self, time: float, reading: Mapping[str, float]) -> bool:
        """Whether the pushed sample is one of the span's (counted, nothing to test now);
        otherwise the monitor's memory is at it, ready to test it alone."""
        lookahead, monitor = self.lookahead, self.monitor
        if lookahead is None:
            return False
        if not lookahead.announced(monitor.count + self.pushed, time, reading):
            self.settle()
            self.lookahead = None  # not the announced sample: frame by frame again
            return False
        if self.span is None and monitor.count > self._after:
            self.span = plan_span(monitor)
            if self.span is None:  # one by one for now: again a frame later, then less
                # and less often
                self._refusals += 1
                frames = 1 if self._refusals <= EAGER_PLANS else (
                    REPLAN_FRAMES * 2 ** min(self._refusals - EAGER_PLANS, 12))
                self._after = monitor.count + frames * monitor.frame_size
        if self.span is None:
            return False
        if self.pushed < self.span.stop:
            self.pushed += 1
            return True
        self.settle()  # this sample raises evidence: it is tested alone
        self._after = monitor.count
        return False

    def quiet_ahead(self) -> int:
        """Announced samples that will raise no evidence, from the next one on (those of
        the span planned; 0 before a plan)."""
        return 0 if self.span is None else self.span.stop - self.pushed

    def take(self, times: Sequence[float], readings: Sequence[Mapping[str, float]]) -> bool:
        """Take the next samples of the planned span at once, as the monitor's ``push``
        would one by one (none raises evidence); false, and none taken, if one is not
        announced."""
        lookahead = self.lookahead
        if lookahead is None or len(times) > self.quiet_ahead() or not (
                lookahead.announced_run(self.monitor.count + self.pushed, times, readings)):
            return False
        self.pushed += len(times)
        return True

    def rows(self, count: int) -> list[tuple[float, ...]]:
        """The readings of the last ``count`` samples taken, by instrument (NaN: none)."""
        assert self.lookahead is not None
        end = self.monitor.count + self.pushed - self.lookahead.anchor
        return list(map(tuple, self.lookahead.array(self.monitor.devices)[end - count : end]
                        .tolist()))

    def suspicious(self, level: float) -> bool | None:
        """Whether a sensor looks faulty after the last sample of the span pushed (None:
        no sample of a span pushed yet, the monitor's memory says)."""
        span = self.span
        if span is None or not self.pushed:
            return None
        return span.latched or bool(span.peak[self.pushed - 1] > level)

    def suspicious_over(self, count: int, level: float = 0.5) -> bool:
        """Whether the monitor's ``suspicious`` would be true before any of the next
        ``count`` samples of the planned span."""
        span, at = self.span, self.pushed
        assert span is not None
        if span.latched:
            return True
        if at == 0:
            if self.monitor.suspicious(level):
                return True
            low, high = 0, count - 1
        else:
            low, high = at - 1, at - 1 + count
        return high > low and bool(span.peak[low:high].max() > level)

    def level_table(self, streams: list[Any], backs: Sequence[int]) -> list[Any]:
        """Each stream's statistics over their thresholds (a row per test, a column per
        sample) after the samples ``backs`` before the last pushed, all of the span."""
        span = self.span
        assert span is not None
        table = span.table[:, [self.pushed - 1 - back for back in backs]]
        out = []
        for stream in streams:
            first = span.rows.get(id(stream))
            if first is None:  # not planned: as it was before the span, throughout
                now = np.array(list(stream.ratios.values()), dtype=float)
                out.append(np.tile(now[:, None], (1, len(backs))))
            else:
                out.append(table[first : first + len(stream.tests)])
        return out

    def levels(self, streams: list[Any]) -> list[dict[str, float]]:
        """Each test's statistic over its threshold of each stream after the last sample."""
        span, at = self.span, self.pushed - 1
        if span is None or at < 0:
            return [dict(stream.ratios) for stream in streams]
        column = span.table[:, at].tolist()
        out = []
        for stream in streams:
            first = span.rows.get(id(stream))
            if first is None:
                out.append(dict(stream.ratios))
            else:
                values = column[first : first + len(stream.tests)]
                out.append(dict(zip(stream.tests, values, strict=True)))
        return out
