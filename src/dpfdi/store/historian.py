"""The store's 1 Hz historian: all the samples of a source at one time in one row.

A row of ``signal_rows`` holds every variable a source recorded at one time: the values as
little-endian float64 (a missing value is NaN) in the order of the row's layout, a row of
``signal_layouts`` listing each variable with its quality and origin. A supervised thruster
records the same variables with the same qualities second after second, so its rows share a
few layouts and a second costs one row instead of one per variable; a quality that changes
(a test turning ``alarm``) makes a new layout, written once. Samples are read back one per
variable, exactly as they were written.
"""

from __future__ import annotations

import json
import math
import sqlite3
import struct
import sys
from array import array
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

from dpfdi.errors import StoreError

__all__ = ["CONVERSION_BATCH", "SIGNAL_TABLES", "Historian", "SignalSample", "convert_signals"]

#: Statements that create the historian's tables.
SIGNAL_TABLES = (
    "CREATE TABLE signal_layouts (id INTEGER PRIMARY KEY, variables TEXT NOT NULL UNIQUE)",
    """CREATE TABLE signal_rows (
        source TEXT NOT NULL, time REAL NOT NULL,
        layout INTEGER NOT NULL REFERENCES signal_layouts (id), "values" BLOB NOT NULL,
        PRIMARY KEY (source, time)) WITHOUT ROWID""",
)

#: Samples of the former table converted at a time when an older store is migrated.
CONVERSION_BATCH = 50_000

_SWAP = sys.byteorder != "little"
_INSERT_ROW = ('INSERT OR REPLACE INTO signal_rows (source, time, layout, "values") '
               "VALUES (?, ?, ?, ?)")
_VALUE = struct.Struct("<d").unpack_from
#: The samples of one source at one time, by variable.
_Frame = dict[str, Sequence[Any]]
#: A layout: each variable's (name, quality, origin), in the order of the row's values.
_Layout = tuple[tuple[str, str, str], ...]


class SignalSample(NamedTuple):
    """One historian sample of a validated signal; a missing value is NaN."""

    time: float
    source: str
    variable: str
    value: float
    quality: str
    origin: str


class _Decoded(NamedTuple):
    layout: _Layout
    position: dict[str, int]


class Historian:
    """The historian's rows of one SQLite connection, written and read as samples.

    Layouts are cached by their id; :meth:`forget` empties the caches after a rollback,
    which may have undone a layout the cache holds.
    """

    def __init__(self, connection: sqlite3.Connection) -> None:
        self._connection = connection
        self._ids: dict[_Layout, int] = {}
        self._layouts: dict[int, _Decoded] = {}

    def forget(self) -> None:
        """Empty the layout caches (they are read again from the file when needed)."""
        self._ids.clear()
        self._layouts.clear()

    def write(self, samples: Iterable[Sequence[Any]]) -> int:
        """Store samples ``(time, source, variable, value, quality, origin)``; their count.

        A sample at the same source, variable and time replaces the stored one (the last
        one given wins); the other variables stored at that time stay.
        """
        frames: dict[tuple[str, float], _Frame] = {}
        frame: _Frame = {}
        last_time = last_source = None
        count = 0
        try:
            for sample in samples:
                time, source, variable, _, _, _ = sample
                if time != last_time or source != last_source:  # a row other than the last one
                    found = frames.get((source, time))
                    frame = frames[source, time] = {} if found is None else found
                    last_time, last_source = time, source
                frame[variable] = sample
                count += 1
        except (TypeError, ValueError):
            raise StoreError("a signal sample is (time, source, variable, value, quality, "
                             "origin)") from None
        self._merge_stored(frames)
        records = []
        for (source, time), frame in frames.items():
            layout = tuple([(variable, sample[4], sample[5])
                            for variable, sample in frame.items()])
            identifier = self._ids.get(layout)
            if identifier is None:
                identifier = self._store_layout(layout)
            try:
                values = array("d", [math.nan if sample[3] is None else sample[3]
                                     for sample in frame.values()])
            except TypeError as error:
                raise StoreError(f"a signal value of {source} at {time} is not a number: "
                                 f"{error}") from None
            if _SWAP:
                values.byteswap()
            records.append((source, time, identifier, values.tobytes()))
        self._insert_rows(records)
        return count

    def write_frames(self, frames: Sequence[Any]) -> int:
        """Store frames ``(time, source, layout, values)`` — a source's samples at one time,
        each variable's ``(name, quality, origin)`` and value (None: missing); the count of
        samples. As :meth:`write` of their samples: when a frame meets a stored row or
        another frame at its time, or names a variable twice, its samples are merged so."""
        keys = {(frame[1], frame[0]) for frame in frames}
        if len(keys) < len(frames) or self._stored_at(keys):
            return self.write([row for frame in frames for row in _rows(frame)])
        records = []
        count = 0
        nan = math.nan
        for time, source, layout, values in frames:
            identifier = self._ids.get(layout)
            if identifier is None:
                if len({name for name, _, _ in layout}) < len(layout):
                    return self.write([row for frame in frames for row in _rows(frame)])
                identifier = self._store_layout(layout)
            try:
                data = array("d", [nan if value is None else value for value in values])
            except TypeError as error:
                raise StoreError(f"a signal value of {source} at {time} is not a number: "
                                 f"{error}") from None
            if len(data) != len(layout):
                raise _mismatch(source, time)
            if _SWAP:
                data.byteswap()
            records.append((source, time, identifier, data.tobytes()))
            count += len(data)
        self._insert_rows(records)
        return count

    def _insert_rows(self, records: list[tuple[str, float, int, bytes]]) -> None:
        """Write the rows (a single one without executemany's setup, which costs more)."""
        if len(records) == 1:
            self._connection.execute(_INSERT_ROW, records[0])
        else:
            self._connection.executemany(_INSERT_ROW, records)

    def _stored_at(self, keys: set[tuple[str, float]]) -> bool:
        """Whether a row is stored within the times of these keys, by source."""
        spans: dict[str, tuple[float, float]] = {}
        try:
            for source, time in keys:
                low, high = spans.get(source, (time, time))
                spans[source] = (min(low, time), max(high, time))
        except TypeError:
            return True  # a time that is not a number: the samples' way refuses it
        sql = "SELECT 1 FROM signal_rows WHERE source = ? AND time >= ? AND time <= ? LIMIT 1"
        return any(self._connection.execute(sql, (source, low, high)).fetchone() is not None
                   for source, (low, high) in spans.items())

    def any(self) -> bool:
        """Whether the historian holds any sample."""
        sql = "SELECT 1 FROM signal_rows LIMIT 1"
        return self._connection.execute(sql).fetchone() is not None

    def read(
        self, source: str | None = None, variable: str | None = None,
        start: float | None = None, end: float | None = None,
    ) -> list[SignalSample]:
        """Samples with ``start <= time <= end``, by source, variable and time.

        Only the rows of the sources asked for within the time range are read; ``None``
        places no condition.
        """
        conditions = [("time >= ?", start), ("time <= ?", end)]
        used = [(condition, value) for condition, value in conditions if value is not None]
        where = "".join(f" AND {condition}" for condition, _ in used)
        parameters: list[Any] = [value for _, value in used]
        if source is not None:
            sql = 'SELECT source, time, layout, "values" FROM signal_rows WHERE source = ?'
            parameters.insert(0, source)
        elif not used:
            sql = 'SELECT source, time, layout, "values" FROM signal_rows WHERE 1'
        else:  # one search of the time range per source rather than a scan of every row
            sql = ('WITH RECURSIVE sources (name) AS (SELECT min(source) FROM signal_rows '
                   "UNION ALL SELECT (SELECT min(source) FROM signal_rows WHERE source > name) "
                   "FROM sources WHERE name IS NOT NULL) "
                   'SELECT source, time, layout, "values" FROM sources '
                   "JOIN signal_rows ON source = name WHERE 1")
        cursor = self._connection.cursor()
        cursor.row_factory = None
        rows = cursor.execute(f"{sql}{where} ORDER BY source, time", parameters)
        if variable is not None:
            return self._read_variable(rows, variable)
        samples: list[SignalSample] = []
        series: dict[str, list[SignalSample]] = {}
        current = None
        for row_source, time, identifier, data in rows:
            if row_source != current:
                samples += _in_order(series)
                series, current = {}, row_source
            values = array("d", data)
            if _SWAP:
                values.byteswap()
            layout = self._layout(identifier).layout
            for (name, quality, origin), value in zip(layout, values, strict=True):
                sample = SignalSample(time, row_source, name, value, quality, origin)
                found = series.get(name)
                if found is None:
                    series[name] = [sample]
                else:
                    found.append(sample)
        return samples + _in_order(series)

    def _read_variable(self, rows: Iterable[Any], variable: str) -> list[SignalSample]:
        samples = []
        for source, time, identifier, data in rows:
            layout, position = self._layout(identifier)
            index = position.get(variable)
            if index is not None:
                _, quality, origin = layout[index]
                value = _VALUE(data, 8 * index)[0]
                samples.append(SignalSample(time, source, variable, value, quality, origin))
        return samples

    def _merge_stored(self, frames: dict[tuple[str, float], _Frame]) -> None:
        """Complete each frame with the stored variables it does not replace."""
        spans: dict[str, tuple[float, float]] = {}
        try:
            for source, time in frames:
                low, high = spans.get(source, (time, time))
                spans[source] = (min(low, time), max(high, time))
        except TypeError:
            return  # a time that is not a number: the insert refuses it
        sql = ('SELECT time, layout, "values" FROM signal_rows '
               "WHERE source = ? AND time >= ? AND time <= ?")
        for source, (low, high) in spans.items():
            for time, identifier, data in self._connection.execute(sql, (source, low, high)):
                frame = frames.get((source, time))
                if frame is None:
                    continue
                stored: _Frame = {}
                values = array("d", data)
                if _SWAP:
                    values.byteswap()
                layout = self._layout(identifier).layout
                for (name, quality, origin), value in zip(layout, values, strict=True):
                    stored[name] = (time, source, name, value, quality, origin)
                stored.update(frame)
                frames[source, time] = stored

    def _store_layout(self, layout: _Layout) -> int:
        if not all(isinstance(field, str) for names in layout for field in names):
            raise StoreError("a signal's variable, quality and origin are text")
        text = json.dumps(layout, separators=(",", ":"))
        connection = self._connection
        connection.execute("INSERT OR IGNORE INTO signal_layouts (variables) VALUES (?)", (text,))
        row = connection.execute("SELECT id FROM signal_layouts WHERE variables = ?", (text,))
        identifier = int(row.fetchone()[0])
        self._ids[layout] = identifier
        return identifier

    def _layout(self, identifier: int) -> _Decoded:
        decoded = self._layouts.get(identifier)
        if decoded is None:
            row = self._connection.execute(
                "SELECT variables FROM signal_layouts WHERE id = ?", (identifier,)).fetchone()
            if row is None:
                raise StoreError(f"historian layout {identifier} is missing from the store")
            layout: _Layout = tuple((str(name), str(quality), str(origin))
                                    for name, quality, origin in json.loads(row[0]))
            position = {name: index for index, (name, _, _) in enumerate(layout)}
            decoded = self._layouts[identifier] = _Decoded(layout, position)
        return decoded


def _rows(frame: Sequence[Any]) -> list[tuple[Any, ...]]:
    """A frame's samples."""
    time, source, layout, values = frame
    if len(layout) != len(values):
        raise _mismatch(source, time)
    return [(time, source, name, value, quality, origin)
            for (name, quality, origin), value in zip(layout, values, strict=True)]


def _mismatch(source: Any, time: Any) -> StoreError:
    return StoreError(f"a historian frame of {source} at {time} has not one value per variable")


def _in_order(series: dict[str, list[SignalSample]]) -> list[SignalSample]:
    return [sample for name in sorted(series) for sample in series[name]]


def convert_signals(connection: sqlite3.Connection) -> None:
    """Move the samples of the historian's former table ``signals``, one row per variable,
    into ``signal_rows``, in batches of whole seconds by time."""
    historian = Historian(connection)
    cursor = connection.cursor()
    cursor.row_factory = None
    cursor.execute("SELECT time, source, variable, value, quality, origin FROM signals "
                   "ORDER BY time")
    carried: list[Any] = []
    while batch := cursor.fetchmany(CONVERSION_BATCH):
        rows = carried + batch
        cut = len(rows)
        while cut and rows[cut - 1][0] == rows[-1][0]:  # the last time may go on
            cut -= 1
        historian.write(rows[:cut])
        carried = rows[cut:]
    historian.write(carried)
