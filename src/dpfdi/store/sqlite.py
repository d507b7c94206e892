"""The permanent record in one SQLite file: events, alarms, verdicts, signals and checkpoints.

WAL mode lets the command-line tool and the web app read while the supervisor writes; with
``synchronous=NORMAL`` a commit survives the death of the process (``kill -9``) and a power loss
may undo the last commits but never corrupts the file. A record with a dedupe key is written
once, so replaying the input after a crash neither loses nor doubles a record. The schema
version lives in ``PRAGMA user_version`` and is migrated forward on open
(:mod:`dpfdi.store.migrations`).
"""

from __future__ import annotations

import json
import os
import sqlite3
import time as clock
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from typing import Any

from dpfdi.errors import ConfigError, StoreError
from dpfdi.store.historian import Historian, SignalSample
from dpfdi.store.migrations import APPLICATION_ID, MIGRATIONS, SCHEMA_VERSION, migrate
from dpfdi.supervisor.alarms import STANDING_STATES, Alarm, AlarmTransition

__all__ = [
    "APPLICATION_ID", "MIGRATIONS", "SCHEMA_VERSION", "CommentRecord", "EventRecord",
    "SignalSample", "Store", "StoreError", "VerdictRecord", "utc_now",
]

#: How long a writer waits for another writer's transaction to end [s].
BUSY_TIMEOUT = 10.0


@dataclass(frozen=True)
class EventRecord:
    """One event of the log (``data`` holds the event's details)."""

    id: int
    time: float
    kind: str
    source: str
    sensor: str | None
    message: str
    data: dict[str, Any]
    dedupe_key: str | None
    wall_time: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


@dataclass(frozen=True)
class VerdictRecord:
    """One diagnosis verdict of a source (``status``: healthy, isolated or ambiguous)."""

    id: int
    time: float
    source: str
    status: str
    faulty_group: str | None
    faulty_device: str | None
    fault_type: str | None
    data: dict[str, Any]
    dedupe_key: str | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


@dataclass(frozen=True)
class CommentRecord:
    """An operator's comment on an alarm (``action``: comment, or the action it came with)."""

    id: int
    alarm_id: int
    time: float
    wall_time: str
    operator: str
    text: str
    action: str
    dedupe_key: str | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)


def _json(value: Any, what: str) -> str:
    try:
        return json.dumps(value, sort_keys=True, allow_nan=False, separators=(",", ":"))
    except (TypeError, ValueError) as error:
        raise StoreError(f"{what} cannot be stored as JSON: {error}") from error


class Store:
    """The permanent record of one vessel in a SQLite file (created if missing).

    Every write outside :meth:`transaction` commits at once.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> directory = tempfile.TemporaryDirectory()
    >>> store = Store(pathlib.Path(directory.name) / "vessel.db")
    >>> event = dict(time=10.0, kind="sensor-fault", source="T1", message="ia_r disagrees")
    >>> store.append_event(**event, dedupe_key="T1/10.0/ia_r")
    1
    >>> store.append_event(**event, dedupe_key="T1/10.0/ia_r") is None
    True
    >>> [record.message for record in store.events(source="T1")]
    ['ia_r disagrees']
    >>> store.close(); directory.cleanup()
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        self._depth = 0
        try:
            connection = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT, isolation_level=None)
        except sqlite3.Error as error:
            raise StoreError(f"{self.path}: cannot open the store: {error}") from error
        self._connection = connection
        self._historian = Historian(connection)
        connection.row_factory = sqlite3.Row
        try:
            self._connection.execute("PRAGMA foreign_keys = ON")
            self._connection.execute("PRAGMA journal_mode = WAL")
            self._connection.execute("PRAGMA synchronous = NORMAL")
            self._migrate()
        except BaseException as error:
            connection.close()
            if isinstance(error, sqlite3.DatabaseError) and "not a database" in str(error):
                raise StoreError(_not_sqlite(self.path)) from None
            if isinstance(error, sqlite3.Error):
                raise StoreError(f"{self.path}: cannot open the store: {error}") from error
            raise

    def close(self) -> None:
        """Close the file; a transaction still open is rolled back."""
        self._connection.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exception: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[None]:
        """Commit everything written inside at once, or nothing if an exception escapes.

        Nested calls are savepoints: only the outermost commits, and an exception caught
        between two levels undoes the inner level only.
        """
        depth = self._depth
        begin, commit, undo = "BEGIN IMMEDIATE", "COMMIT", ["ROLLBACK"]
        if depth:
            name = f"level_{depth}"
            begin, commit = f"SAVEPOINT {name}", f"RELEASE {name}"
            undo = [f"ROLLBACK TO {name}", commit]
        try:
            self._connection.execute(begin)
        except sqlite3.OperationalError as error:
            raise StoreError(f"{self.path}: cannot start a transaction: {error}") from error
        self._depth += 1
        committed = False
        try:
            yield
            self._connection.execute(commit)
            committed = True
        except sqlite3.IntegrityError as error:
            raise StoreError(f"{self.path}: write refused: {error}") from error
        finally:
            self._depth = depth
            if not committed:
                self._historian.forget()
                if self._connection.in_transaction:
                    for statement in undo:
                        self._connection.execute(statement)

    def append_event(
        self, time: float, kind: str, source: str, message: str, *, sensor: str | None = None,
        data: Mapping[str, Any] | None = None, dedupe_key: str | None = None,
        wall_time: str | None = None,
    ) -> int | None:
        """Log an event; its id, or ``None`` if ``dedupe_key`` was already written.

        ``time`` is the stream's; ``wall_time`` the UTC wall clock (ISO 8601), now if not given.
        """
        return self._insert_once("events", {
            "time": time, "kind": kind, "source": source, "sensor": sensor, "message": message,
            "data": _json(dict(data or {}), "event data"), "dedupe_key": dedupe_key,
            "wall_time": wall_time or utc_now()})

    def events(
        self, *, since: float | None = None, until: float | None = None, kind: str | None = None,
        source: str | None = None, limit: int | None = None,
    ) -> list[EventRecord]:
        """Events with ``since <= time <= until``, by time then id (the first ``limit``)."""
        filters = [("time >= ?", since), ("time <= ?", until), ("kind = ?", kind),
                   ("source = ?", source)]
        rows = self._select("events", filters, "time, id", limit)
        return [EventRecord(**{**dict(row), "data": json.loads(row["data"])}) for row in rows]

    def sources(self) -> list[str]:
        """Every source named by an event or an alarm (a thruster, ``vessel``), sorted."""
        sql = "SELECT source FROM events UNION SELECT source FROM alarms ORDER BY source"
        return [row[0] for row in self._connection.execute(sql)]

    def save_alarm(self, alarm: Alarm) -> None:
        """Insert or update the alarm's row."""
        record = alarm.to_dict()
        updates = ", ".join(f"{name} = excluded.{name}" for name in record if name != "id")
        sql = f"{_insert('alarms', record)} ON CONFLICT (id) DO UPDATE SET {updates}"
        self._write(sql, tuple(record.values()))

    def alarm(self, alarm_id: int) -> Alarm | None:
        """The alarm with this id, or ``None``."""
        rows = self._select("alarms", [("id = ?", alarm_id)], "id", None)
        return _alarm(rows[0]) if rows else None

    def alarms(self, standing_only: bool = False) -> list[Alarm]:
        """Every alarm (or only those that need the operator), by id."""
        states = sorted(STANDING_STATES) if standing_only else []
        sql = "SELECT * FROM alarms"
        if standing_only:
            sql += f" WHERE state IN ({', '.join('?' * len(states))})"
        return [_alarm(row) for row in self._connection.execute(sql + " ORDER BY id", states)]

    def record_transition(
        self, transition: AlarmTransition, dedupe_key: str | None = None
    ) -> int | None:
        """Log an alarm transition; its id, or ``None`` if ``dedupe_key`` was already written.

        Its alarm must be saved first, at the latest in the same transaction. A transition
        without a wall-clock time gets the present one.
        """
        record = {**transition.to_dict(), "dedupe_key": dedupe_key}
        record["wall_time"] = record.get("wall_time") or utc_now()
        return self._insert_once("alarm_transitions", record)

    def transitions(self, alarm_id: int | None = None) -> list[AlarmTransition]:
        """Alarm transitions (of one alarm, or of all), by time then id."""
        rows = self._select("alarm_transitions", [("alarm_id = ?", alarm_id)], "time, id", None)
        return [AlarmTransition.from_dict(dict(row)) for row in rows]

    def record_comment(
        self, alarm_id: int, time: float, operator: str, text: str, *, action: str = "comment",
        wall_time: str | None = None, dedupe_key: str | None = None,
    ) -> int | None:
        """Keep a comment on an alarm; its id, or ``None`` if ``dedupe_key`` was already written.

        ``time`` is the stream's; ``wall_time`` the UTC wall clock (ISO 8601), now if not given.
        """
        return self._insert_once("alarm_comments", {
            "alarm_id": alarm_id, "time": time, "wall_time": wall_time or utc_now(),
            "operator": operator, "text": text, "action": action, "dedupe_key": dedupe_key})

    def comments(self, alarm_id: int | None = None) -> list[CommentRecord]:
        """Comments on alarms (on one, or on all), in the order they were made."""
        rows = self._select("alarm_comments", [("alarm_id = ?", alarm_id)], "id", None)
        return [CommentRecord(**dict(row)) for row in rows]

    def record_verdict(
        self, time: float, source: str, status: str, *, faulty_group: str | None = None,
        faulty_device: str | None = None, fault_type: str | None = None,
        data: Mapping[str, Any] | None = None, dedupe_key: str | None = None,
    ) -> int | None:
        """Log a diagnosis verdict; its id, or ``None`` if ``dedupe_key`` was already written."""
        return self._insert_once("verdicts", {
            "time": time, "source": source, "status": status, "faulty_group": faulty_group,
            "faulty_device": faulty_device, "fault_type": fault_type,
            "data": _json(dict(data or {}), "verdict data"), "dedupe_key": dedupe_key})

    def verdicts(
        self, *, since: float | None = None, until: float | None = None,
        source: str | None = None, status: str | None = None, limit: int | None = None,
    ) -> list[VerdictRecord]:
        """Verdicts with ``since <= time <= until``, by time then id (the first ``limit``)."""
        filters = [("time >= ?", since), ("time <= ?", until), ("source = ?", source),
                   ("status = ?", status)]
        rows = self._select("verdicts", filters, "time, id", limit)
        return [VerdictRecord(**{**dict(row), "data": json.loads(row["data"])}) for row in rows]

    def record_signals(self, rows: Iterable[Sequence[Any]]) -> int:
        """Store historian samples ``(time, source, variable, value, quality, origin)``.

        A sample at the same source, variable and time replaces the stored one; returns the count.
        The samples of one source and time are kept in one row (:mod:`dpfdi.store.historian`).
        """
        with self.transaction():
            return self._historian.write(rows)

    def record_frames(self, frames: Sequence[Any]) -> int:
        """Store historian frames ``(time, source, layout, values)``, each a source's samples
        at one time (:class:`~dpfdi.supervisor.historian.HistorianFrame`), as
        :meth:`record_signals` stores their samples; returns the count of samples. Inside a
        :meth:`transaction` they are written in it, with no savepoint of their own (a frame
        is refused before any row is written)."""
        if self._depth:
            return self._historian.write_frames(frames)
        with self.transaction():
            return self._historian.write_frames(frames)

    def has_signals(self) -> bool:
        """Whether the historian holds any sample."""
        return self._historian.any()

    def signals(
        self, source: str | None = None, variable: str | None = None,
        start: float | None = None, end: float | None = None,
    ) -> list[SignalSample]:
        """Historian samples with ``start <= time <= end``, by source, variable and time."""
        return self._historian.read(source, variable, start, end)

    def save_state(self, key: str, value: Any, *, time: float | None = None) -> None:
        """Checkpoint a JSON-ready value under ``key`` (``time``: wall clock if not given)."""
        updated = clock.time() if time is None else time
        self._write("INSERT OR REPLACE INTO state (key, value, updated) VALUES (?, ?, ?)",
                    (key, _json(value, f"state {key!r}"), updated))

    def load_state(self, key: str, default: Any = None) -> Any:
        """The value checkpointed under ``key``, or ``default``."""
        found = self._connection.execute("SELECT value FROM state WHERE key = ?",
                                         (key,)).fetchone()
        return json.loads(found[0]) if found is not None else default

    def state_time(self, key: str) -> float | None:
        """The time the value under ``key`` was checkpointed at, or ``None``."""
        row = self._connection.execute("SELECT updated FROM state WHERE key = ?", (key,))
        found = row.fetchone()
        return None if found is None else float(found[0])

    def _migrate(self) -> None:
        """Check the file is a dpfdi store this version can read, and bring its schema up."""
        migrate(self._connection, self.path, self.transaction)

    def _pragma(self, name: str) -> int:
        return int(self._connection.execute(f"PRAGMA {name}").fetchone()[0])

    def _write(self, sql: str, parameters: Sequence[Any]) -> sqlite3.Cursor:
        try:
            return self._connection.execute(sql, parameters)
        except sqlite3.IntegrityError as error:
            raise StoreError(f"{self.path}: write refused: {error}") from error

    def _insert_once(self, table: str, record: Mapping[str, Any]) -> int | None:
        sql = f"{_insert(table, record)} ON CONFLICT (dedupe_key) DO NOTHING"
        cursor = self._write(sql, tuple(record.values()))
        return cursor.lastrowid if cursor.rowcount else None

    def _select(
        self, table: str, filters: Sequence[tuple[str, Any]], order: str, limit: int | None
    ) -> list[sqlite3.Row]:
        """Rows of ``table`` meeting every filter whose value is not ``None``."""
        if limit is not None and limit < 0:
            raise ConfigError(f"limit must be 0 or more, got {limit}")
        used = [(condition, value) for condition, value in filters if value is not None]
        where = " WHERE " + " AND ".join(condition for condition, _ in used) if used else ""
        sql = f"SELECT * FROM {table}{where} ORDER BY {order}"
        sql += "" if limit is None else f" LIMIT {int(limit)}"
        return self._connection.execute(sql, [value for _, value in used]).fetchall()


def utc_now() -> str:
    """The UTC wall-clock time as ISO 8601, to the millisecond.

    >>> utc_now().endswith("Z") and utc_now()[10] == "T"
    True
    """
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _insert(table: str, record: Mapping[str, Any]) -> str:
    return f"INSERT INTO {table} ({', '.join(record)}) VALUES ({', '.join('?' * len(record))})"


def _alarm(row: sqlite3.Row) -> Alarm:
    return Alarm.from_dict({**dict(row), "active": bool(row["active"]),
                            "shelved_until_clear": bool(row["shelved_until_clear"])})


def _not_sqlite(path: str) -> str:
    """What is wrong with a file that exists, is not empty and is not a SQLite database.

    SQLite itself reads the header (``PRAGMA journal_mode`` fails on such a file): opening
    and closing the file here would drop every POSIX lock this process holds on it, those
    of its other connections too, and another process could then delete the WAL in use.
    """
    return (f"{path}: not a SQLite database; expected a dpfdi store "
            f"(SQLite, schema version {SCHEMA_VERSION})")
