"""Samples read in blocks: a stream that can also hand out its next samples as arrays.

A recording replayed as fast as possible is read ahead of the supervisor, many samples
at a time. Its readings then travel as one array (samples × columns) in a
:class:`ReadingTable`, which makes a sample's reading mapping only when something asks
for that sample (the supervisor steps it alone): the samples a planned span takes at
once are never made into mappings at all. :class:`Samples` is the stream — an iterator
of :class:`Sample` as before, and :meth:`Samples.block` for the next samples as one
:class:`Block`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from itertools import chain, islice
from typing import Any, NamedTuple, overload

import numpy as np
from numpy.typing import NDArray

__all__ = ["Block", "ReadingTable", "Sample", "Samples", "gathered", "in_blocks"]

FloatArray = NDArray[np.float64]

#: Samples of a stream of single samples gathered into one block.
BLOCK = 4000


class Sample(NamedTuple):
    """One row: its position (1-based line or row number), time and readings (immutable,
    and cheap to make: a recording replayed as fast as possible makes one per row)."""

    row: int
    time: float
    reading: dict[str, float]
    problems: tuple[str, ...] = ()


class ReadingTable(Sequence[dict[str, float]]):
    """The readings of consecutive samples as one array (samples × ``columns``, NaN: no
    reading). A sample's mapping is made the first time it is asked for and is the same
    object afterwards — whoever was announced the table recognises the sample pushed by
    it. A slice is a view of the same table."""

    __slots__ = ("_made", "_start", "_stop", "_values", "columns")

    def __init__(self, columns: Sequence[str], values: FloatArray) -> None:
        self.columns = tuple(columns)
        self._values = values
        self._start, self._stop = 0, len(values)
        self._made: list[dict[str, float] | None] = [None] * len(values)

    def __len__(self) -> int:
        return self._stop - self._start

    @overload
    def __getitem__(self, k: int) -> dict[str, float]: ...

    @overload
    def __getitem__(self, k: slice) -> ReadingTable: ...

    def __getitem__(self, k: Any) -> Any:
        if isinstance(k, slice):
            start, stop, step = k.indices(len(self))
            if step != 1:
                return [self[i] for i in range(start, stop, step)]
            view = object.__new__(ReadingTable)
            view.columns, view._values, view._made = self.columns, self._values, self._made
            view._start = self._start + start
            view._stop = self._start + max(start, stop)
            return view
        index = k + len(self) if k < 0 else k
        if not 0 <= index < len(self):
            raise IndexError("reading index out of range")
        at = self._start + index
        made = self._made[at]
        if made is None:
            made = self._made[at] = dict(zip(self.columns, self._values[at].tolist(),
                                             strict=True))
        return made

    def array(self, devices: Sequence[str]) -> FloatArray:
        """The readings of ``devices`` (a copy, samples × devices; NaN: a device that is
        not a column)."""
        rows = self._values[self._start : self._stop]
        out = np.full((len(rows), len(devices)), np.nan)
        for k, device in enumerate(devices):
            if device in self.columns:
                out[:, k] = rows[:, self.columns.index(device)]
        return out

    def same(self, other: object) -> bool:
        """Whether ``other`` is a view of the same samples of the same table."""
        return isinstance(other, ReadingTable) and other._values is self._values and (
            other._start == self._start and other._stop == self._stop)

    def renamed(self, names: Mapping[str, str]) -> ReadingTable:
        """The same readings, their columns renamed (a column not in ``names`` keeps its
        name)."""
        return ReadingTable([names.get(c, c) for c in self.columns],
                            self._values[self._start : self._stop])


@dataclass(frozen=True)
class Block:
    """Consecutive samples: their rows, times, readings and problems (by position in
    the block; most blocks have none)."""

    rows: Sequence[int]
    times: list[float]
    readings: Sequence[Mapping[str, float]]
    problems: Mapping[int, tuple[str, ...]]

    def __len__(self) -> int:
        return len(self.times)

    def sample(self, k: int) -> Sample:
        """The ``k``-th sample."""
        reading = self.readings[k]
        return Sample(self.rows[k], self.times[k], reading,  # type: ignore[arg-type]
                      self.problems.get(k, ()))

    def piece(self, start: int, stop: int) -> Block:
        """Samples ``start`` to ``stop - 1``."""
        problems = {k - start: p for k, p in self.problems.items() if start <= k < stop}
        return Block(self.rows[start:stop], self.times[start:stop],
                     self.readings[start:stop], problems)

    @staticmethod
    def of(samples: Sequence[Sample]) -> Block:
        """The block of these samples (their very reading mappings)."""
        return Block([s.row for s in samples], [s.time for s in samples],
                     [s.reading for s in samples],
                     {k: s.problems for k, s in enumerate(samples) if s.problems})

    @staticmethod
    def joined(blocks: Sequence[Block]) -> Block:
        """One block of these, in order."""
        if len(blocks) == 1:
            return blocks[0]
        problems: dict[int, tuple[str, ...]] = {}
        offset = 0
        for block in blocks:
            problems.update({offset + k: p for k, p in block.problems.items()})
            offset += len(block)
        readings: Sequence[Mapping[str, float]]
        tables = [b.readings for b in blocks if isinstance(b.readings, ReadingTable)]
        if len(tables) == len(blocks) and len({t.columns for t in tables}) == 1:
            columns = tables[0].columns
            readings = ReadingTable(columns, np.concatenate([t.array(columns) for t in tables]))
        else:
            readings = list(chain.from_iterable(b.readings for b in blocks))
        return Block(list(chain.from_iterable(b.rows for b in blocks)),
                     list(chain.from_iterable(b.times for b in blocks)), readings, problems)


class Samples(Iterator[Sample]):
    """A stream of samples that arrive in blocks: iterate it sample by sample, or take
    the next ones at once (:meth:`block`). A source that fails does so after the samples
    read before the failure, either way."""

    def __init__(self, blocks: Iterator[Block]) -> None:
        self._blocks = blocks
        self._current: Block | None = None
        self._at = 0

    def __iter__(self) -> Samples:
        return self

    def __next__(self) -> Sample:
        while self._current is None or self._at >= len(self._current):
            self._current, self._at = next(self._blocks), 0
        self._at += 1
        return self._current.sample(self._at - 1)

    def block(self, limit: int) -> Block | None:
        """The next samples, at most ``limit`` (at least one), as one block; None at the
        stream's end."""
        while self._current is None or self._at >= len(self._current):
            following = next(self._blocks, None)
            if following is None:
                return None
            self._current, self._at = following, 0
        start, self._at = self._at, min(self._at + limit, len(self._current))
        current = self._current
        return current if start == 0 and self._at == len(current) else (
            current.piece(start, self._at))

    def renamed(self, names: Mapping[str, str]) -> Samples:
        """The same stream, its readings' columns renamed (a column not in ``names``
        keeps its name)."""
        def blocks() -> Iterator[Block]:
            while (block := self.block(BLOCK)) is not None:
                readings = block.readings
                yield replace(block, readings=(
                    readings.renamed(names) if isinstance(readings, ReadingTable)
                    else [{names.get(c, c): v for c, v in r.items()} for r in readings]))
        return Samples(blocks())


def in_blocks(samples: Iterator[Sample]) -> Samples:
    """``samples`` as a stream of blocks (itself when it is one already)."""
    if isinstance(samples, Samples):
        return samples
    return Samples(gathered(samples, BLOCK, Block.of))


def gathered(samples: Iterator[Sample], size: int,
             make: Callable[[list[Sample]], Block]) -> Iterator[Block]:
    """``samples`` in blocks of at most ``size``, each made by ``make``; a failure comes
    after a block of the samples read before it."""
    while True:
        chunk: list[Sample] = []
        try:
            for sample in islice(samples, size):
                chunk.append(sample)
        except Exception:
            if chunk:
                yield make(chunk)
            raise
        if not chunk:
            return
        yield make(chunk)
