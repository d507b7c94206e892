"""Readings arriving one by one, aligned to the sample times.

The rule, for a sample period ``T`` and a staleness limit ``S`` (seconds of the
source's clock, the readings' SourceTimestamp):

* the sample times are the multiples of ``T``; a reading stamped ``ts`` belongs to
  the sample ``round(ts / T)``;
* at sample time ``t_k`` each instrument's value is its latest reading belonging to
  a sample ``<= k``; it is "no reading" (NaN) if that reading's StatusCode was not
  Good, or if it was taken more than ``S`` before ``t_k`` — the last good value is
  held up to the staleness limit, never longer;
* sample ``k`` is complete as soon as every instrument has a reading belonging to
  ``k`` or later, or a reading of any instrument belongs to a later sample (the
  source's clock has moved on: the late instruments are held). Samples in between
  with no reading at all are not made up: the supervisor sees the gap.

Readings delivered together (one OPC UA publish response) are taken in the order
of their timestamps, so a server that groups its notifications by item gives the
same samples as one that interleaves them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from dpfdi.checks import positive

__all__ = ["Aligner", "Reading"]


@dataclass(frozen=True)
class Reading:
    """One value of one instrument: source timestamp [s], quality."""

    instrument: str
    value: float
    timestamp: float
    good: bool = True


class Aligner:
    """Build samples on the model's time grid from readings.

    Examples
    --------
    >>> aligner = Aligner(["a", "b"], period=0.1, staleness=0.25)
    >>> aligner.push([Reading("a", 1.0, 10.0), Reading("b", 2.0, 10.0)])
    [(10.0, {'a': 1.0, 'b': 2.0})]
    >>> aligner.push([Reading("a", 1.5, 10.1)])   # b is late: wait
    []
    >>> aligner.push([Reading("a", 1.7, 10.2)])   # the clock moved on: b is held
    [(10.1, {'a': 1.5, 'b': 2.0})]
    """

    def __init__(self, instruments: Sequence[str], period: float, staleness: float) -> None:
        positive("Aligner", "period", period)
        positive("Aligner", "staleness", staleness)
        self.instruments = tuple(instruments)
        self.period = period
        self.staleness = staleness
        # Per instrument: readings not yet superseded, as (slot, reading), in time order.
        self._pending: dict[str, list[tuple[int, Reading]]] = {i: [] for i in self.instruments}
        self._latest: dict[str, Reading | None] = {i: None for i in self.instruments}
        self._next: int | None = None
        self._newest = -(2**62)

    def slot(self, timestamp: float) -> int:
        """The sample a reading stamped ``timestamp`` belongs to."""
        return int(math.floor(timestamp / self.period + 0.5))

    def push(self, readings: Iterable[Reading]) -> list[tuple[float, dict[str, float]]]:
        """Take a batch of readings; return the samples completed."""
        out: list[tuple[float, dict[str, float]]] = []
        for reading in sorted(readings, key=lambda r: r.timestamp):
            if reading.instrument not in self._pending or not math.isfinite(reading.timestamp):
                continue
            k = self.slot(reading.timestamp)
            if self._next is not None and k < self._next:
                continue  # belongs to a sample already emitted: too late
            if self._next is None:
                self._next = k
            self._pending[reading.instrument].append((k, reading))
            self._newest = max(self._newest, k)
            out.extend(self._complete())
        return out

    def reset(self) -> None:
        """Forget every reading (after a reconnection)."""
        for name in self.instruments:
            self._pending[name] = []
            self._latest[name] = None
        self._next = None
        self._newest = -(2**62)

    def _complete(self) -> list[tuple[float, dict[str, float]]]:
        out = []
        while self._next is not None and self._next <= self._newest:
            k = self._next
            fresh = all(
                any(slot >= k for slot, _ in self._pending[name]) for name in self.instruments
            )
            if not fresh and self._newest <= k:
                break
            out.append(self._emit(k))
            later = [slot for name in self.instruments for slot, _ in self._pending[name]]
            self._next = min(later) if later else k + 1
            self._next = max(self._next, k + 1)
        return out

    def _emit(self, k: int) -> tuple[float, dict[str, float]]:
        time = k * self.period
        values: dict[str, float] = {}
        for name in self.instruments:
            queue = self._pending[name]
            while queue and queue[0][0] <= k:
                self._latest[name] = queue.pop(0)[1]
            latest = self._latest[name]
            fresh = latest is not None and time - latest.timestamp <= self.staleness + 1e-9
            good = latest is not None and latest.good and fresh
            values[name] = latest.value if good and latest is not None else math.nan
        return round(time, 9), values
