"""The store's schema: its versions and the migration of an older file to this one.

A dpfdi store is a SQLite file marked by ``PRAGMA application_id`` (:data:`APPLICATION_ID`)
whose schema version is ``PRAGMA user_version``. :data:`MIGRATIONS` holds, for each version
``n``, the statements that bring a file from ``n`` to ``n + 1`` (SQL, or a function of the
connection where SQL alone cannot convert the data); a file is brought up in one transaction,
so a failed migration leaves it as it was.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from contextlib import AbstractContextManager

from dpfdi.errors import StoreError
from dpfdi.store.historian import SIGNAL_TABLES, convert_signals

__all__ = ["APPLICATION_ID", "MIGRATIONS", "SCHEMA_VERSION", "migrate"]

#: ``PRAGMA application_id`` of a dpfdi store ("DPFD" in ASCII).
APPLICATION_ID = 0x44504644

#: One step of a migration: an SQL statement, or a function that converts the data.
Step = str | Callable[[sqlite3.Connection], None]

#: Statements that bring the schema from version ``n`` to ``n + 1``, for each ``n`` in order.
MIGRATIONS: tuple[tuple[Step, ...], ...] = (
    (
        """CREATE TABLE events (
            id INTEGER PRIMARY KEY, time REAL NOT NULL, kind TEXT NOT NULL, source TEXT NOT NULL,
            sensor TEXT, message TEXT NOT NULL, data TEXT NOT NULL DEFAULT '{}',
            dedupe_key TEXT UNIQUE)""",
        "CREATE INDEX events_by_time ON events (time, id)",
        "CREATE INDEX events_by_kind ON events (kind, time)",
        "CREATE INDEX events_by_source ON events (source, time)",
        """CREATE TABLE alarms (
            id INTEGER PRIMARY KEY, key TEXT NOT NULL UNIQUE, source TEXT NOT NULL, sensor TEXT,
            kind TEXT NOT NULL, priority TEXT NOT NULL, state TEXT NOT NULL,
            active INTEGER NOT NULL CHECK (active IN (0, 1)), message TEXT NOT NULL,
            raised_at REAL, acknowledged_by TEXT, acknowledged_at REAL, shelved_until REAL,
            updated_at REAL NOT NULL)""",
        "CREATE INDEX alarms_by_state ON alarms (state)",
        """CREATE TABLE alarm_transitions (
            id INTEGER PRIMARY KEY,
            alarm_id INTEGER NOT NULL REFERENCES alarms (id) DEFERRABLE INITIALLY DEFERRED,
            key TEXT NOT NULL, time REAL NOT NULL, from_state TEXT NOT NULL,
            to_state TEXT NOT NULL, reason TEXT NOT NULL, operator TEXT, dedupe_key TEXT UNIQUE)""",
        "CREATE INDEX alarm_transitions_by_alarm ON alarm_transitions (alarm_id, time)",
        "CREATE INDEX alarm_transitions_by_time ON alarm_transitions (time, id)",
        """CREATE TABLE verdicts (
            id INTEGER PRIMARY KEY, time REAL NOT NULL, source TEXT NOT NULL,
            status TEXT NOT NULL, faulty_group TEXT, faulty_device TEXT, fault_type TEXT,
            data TEXT NOT NULL DEFAULT '{}', dedupe_key TEXT UNIQUE)""",
        "CREATE INDEX verdicts_by_time ON verdicts (time, id)",
        "CREATE INDEX verdicts_by_source ON verdicts (source, time)",
        """CREATE TABLE signals (
            time REAL NOT NULL, source TEXT NOT NULL, variable TEXT NOT NULL, value REAL,
            quality TEXT NOT NULL, origin TEXT NOT NULL,
            PRIMARY KEY (source, variable, time)) WITHOUT ROWID""",
        "CREATE INDEX signals_by_time ON signals (time)",
        "CREATE TABLE state (key TEXT PRIMARY KEY, value TEXT NOT NULL, updated REAL NOT NULL)",
    ),
    (  # the UTC wall-clock time (ISO 8601) of every event, transition and acknowledgment
        "ALTER TABLE events ADD COLUMN wall_time TEXT",
        "ALTER TABLE alarm_transitions ADD COLUMN wall_time TEXT",
        "ALTER TABLE alarms ADD COLUMN acknowledged_wall_time TEXT",
    ),
    (  # the operators' comments on each alarm, those already in the journal included
        """CREATE TABLE alarm_comments (
            id INTEGER PRIMARY KEY,
            alarm_id INTEGER NOT NULL REFERENCES alarms (id) DEFERRABLE INITIALLY DEFERRED,
            time REAL NOT NULL, wall_time TEXT NOT NULL, operator TEXT NOT NULL,
            text TEXT NOT NULL, action TEXT NOT NULL, dedupe_key TEXT UNIQUE)""",
        "CREATE INDEX alarm_comments_by_alarm ON alarm_comments (alarm_id, id)",
        """INSERT INTO alarm_comments (alarm_id, time, wall_time, operator, text, action)
            SELECT alarm_id, time, wall_time, operator, text, action FROM (SELECT
                coalesce(json_extract(data, '$.alarm_id'),
                         json_extract(data, '$.transition.alarm_id')) AS alarm_id, time,
                coalesce(wall_time, json_extract(data, '$.wall_time'), '') AS wall_time,
                coalesce(json_extract(data, '$.operator'), '') AS operator,
                trim(coalesce(json_extract(data, '$.comment'), '')) AS text,
                coalesce(json_extract(data, '$.action'), 'comment') AS action, id
                FROM events WHERE kind = 'alarm')
            WHERE text != '' AND alarm_id IN (SELECT id FROM alarms) ORDER BY id""",
    ),
    (  # one-shot shelves: shelved until the condition clears, without an end time
        "ALTER TABLE alarms ADD COLUMN shelved_until_clear INTEGER NOT NULL DEFAULT 0 "
        "CHECK (shelved_until_clear IN (0, 1))",
    ),
    (  # the historian: one row per source and time instead of one per variable
        *SIGNAL_TABLES,
        convert_signals,
        "DROP TABLE signals",
    ),
)

#: Schema version this dpfdi writes and reads.
SCHEMA_VERSION = len(MIGRATIONS)


def migrate(connection: sqlite3.Connection, path: str,
            transaction: Callable[[], AbstractContextManager[None]]) -> None:
    """Check the file at ``path`` is a dpfdi store this version can read, and bring its schema
    up to :data:`SCHEMA_VERSION` inside ``transaction()``."""
    if _pragma(connection, "user_version") == SCHEMA_VERSION:
        _check_application(connection, path)
        return
    with transaction():
        _check_application(connection, path)
        version = _pragma(connection, "user_version")
        if version > SCHEMA_VERSION:
            raise StoreError(f"{path}: schema version {version} is newer than this dpfdi "
                             f"reads (version {SCHEMA_VERSION} or older); use a newer dpfdi")
        for statements in MIGRATIONS[version:]:
            for statement in statements:
                if callable(statement):
                    statement(connection)
                else:
                    connection.execute(statement)
        connection.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")


def _check_application(connection: sqlite3.Connection, path: str) -> None:
    application = _pragma(connection, "application_id")
    if application == APPLICATION_ID:
        return
    tables = connection.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
    if application != 0 or tables:
        raise StoreError(f"{path}: another application's SQLite database (application_id "
                         f"{application}, {tables} schema objects); expected a dpfdi store")


def _pragma(connection: sqlite3.Connection, name: str) -> int:
    return int(connection.execute(f"PRAGMA {name}").fetchone()[0])
