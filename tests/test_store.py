"""The SQLite store keeps a consistent permanent record through reopening, replays and kill -9."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

import dpfdi
from dpfdi.errors import ConfigError, DpfdiError
from dpfdi.store import SCHEMA_VERSION, Store, StoreError
from dpfdi.supervisor import AlarmManager, AlarmTransition, Priority


def messages(store: Store) -> list[str]:
    return [event.message for event in store.events()]


def alarm_history() -> tuple[AlarmManager, list[AlarmTransition]]:
    """An alarm list that went through acknowledgement, shelving and clearing."""
    manager = AlarmManager()
    transitions: list[AlarmTransition] = []
    for time, key in enumerate(["T1/ia_r/sensor-fault", "T2/comms", "T1/n_r/range"]):
        transitions += manager.activate(key, time=float(time), source=key[:2], sensor=None,
                                        kind="sensor-fault", priority=Priority.MEDIUM,
                                        message=f"{key} raised")
    transitions += manager.acknowledge(1, operator="dpo", time=5.0, comment="checking")
    transitions += manager.shelve(2, operator="dpo", time=6.0, until=60.0)
    transitions += manager.clear("T1/n_r/range", time=7.0, reason="back in range")
    transitions += manager.clear("T1/ia_r/sensor-fault", time=8.0, reason="agrees again")
    return manager, transitions


def without_wall_time(transitions: list[AlarmTransition]) -> list[AlarmTransition]:
    """Transitions as the alarm list made them, before the store stamped the wall clock."""
    return [dataclasses.replace(t, wall_time=None) for t in transitions]


def test_a_new_store_is_in_wal_mode_at_the_current_schema_version(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    with Store(path) as store:
        # synchronous and foreign_keys are settings of the connection, not of the file.
        assert store._connection.execute("PRAGMA synchronous").fetchone()[0] == 1  # NORMAL
        assert store._connection.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    connection = sqlite3.connect(path)
    try:
        assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert connection.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 5
        tables = {row[0] for row in connection.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        indexes = {row[0] for row in connection.execute(
            "SELECT name FROM sqlite_master WHERE type = 'index' AND sql IS NOT NULL")}
    finally:
        connection.close()
    assert tables == {"events", "alarms", "alarm_transitions", "alarm_comments", "verdicts",
                      "signal_rows", "signal_layouts", "state"}
    assert {"events_by_time", "alarms_by_state"} <= indexes


def test_reopening_keeps_every_kind_of_record(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    manager, transitions = alarm_history()
    with Store(path) as store:
        store.append_event(1.0, "sensor-fault", "T1", "ia_r disagrees", sensor="ia_r",
                           data={"statistic": 3.5})
        for alarm in manager.alarms():
            store.save_alarm(alarm)
        for transition in transitions:
            store.record_transition(transition)
        store.record_verdict(2.0, "T1", "isolated", faulty_group="armature",
                             faulty_device="ia_r", fault_type="bias", data={"detected_at": 1.5})
        store.record_signals([(1.0, "T1", "ia", 10.5, "good", "measured")])
        store.save_state("supervisor", {"alarms": manager.get_state()}, time=9.0)
    with Store(path) as store:
        (event,) = store.events()
        recorded = event.to_dict()
        assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", recorded.pop("wall_time"))
        assert recorded == {
            "id": 1, "time": 1.0, "kind": "sensor-fault", "source": "T1", "sensor": "ia_r",
            "message": "ia_r disagrees", "data": {"statistic": 3.5}, "dedupe_key": None}
        assert store.alarms() == manager.alarms()
        assert without_wall_time(store.transitions()) == transitions
        assert all(t.wall_time for t in store.transitions())
        (verdict,) = store.verdicts()
        assert (verdict.status, verdict.faulty_group, verdict.faulty_device) == (
            "isolated", "armature", "ia_r")
        assert (verdict.fault_type, verdict.data) == ("bias", {"detected_at": 1.5})
        assert json.loads(json.dumps(verdict.to_dict())) == verdict.to_dict()
        assert store.signals() == [(1.0, "T1", "ia", 10.5, "good", "measured")]
        restored = AlarmManager.from_state(store.load_state("supervisor")["alarms"])
        assert restored.alarms() == manager.alarms()


def test_alarms_and_transitions_round_trip(tmp_path: Path) -> None:
    manager, transitions = alarm_history()
    with Store(tmp_path / "vessel.db") as store:
        with store.transaction():
            for transition in transitions:
                store.record_transition(transition)
            for alarm in manager.alarms():
                store.save_alarm(alarm)
        assert store.alarms() == manager.alarms()
        assert store.alarms(standing_only=True) == manager.standing()
        assert [alarm.key for alarm in store.alarms(standing_only=True)] == ["T1/n_r/range"]
        assert store.alarm(2) == manager.get(2)
        assert store.alarm(99) is None
        assert without_wall_time(store.transitions(alarm_id=1)) == [
            t for t in transitions if t.alarm_id == 1]
        assert without_wall_time(store.transitions()) == transitions
        manager.tick(60.0)
        store.save_alarm(manager.get(2))
        assert store.alarm(2) == manager.get(2)
        assert len(store.alarms()) == 3


def test_comments_are_kept_per_alarm_once_each_and_only_for_a_saved_alarm(
    tmp_path: Path,
) -> None:
    manager, _ = alarm_history()
    with Store(tmp_path / "vessel.db") as store:
        for alarm in manager.alarms():
            store.save_alarm(alarm)
        store.record_comment(2, 6.5, "dpo", "pick-up loose", dedupe_key="c/2/1")
        assert store.record_comment(2, 6.5, "dpo", "pick-up loose", dedupe_key="c/2/1") is None
        store.record_comment(1, 7.0, "chief", "checking", action="acknowledge",
                             wall_time="2026-12-15T09:00:00.000Z")
        store.record_comment(2, 9.0, "chief", "pick-up tightened")
        with pytest.raises(StoreError, match="FOREIGN KEY"):
            store.record_comment(99, 9.0, "dpo", "no such alarm")
        assert [(c.alarm_id, c.operator, c.text) for c in store.comments(alarm_id=2)] == [
            (2, "dpo", "pick-up loose"), (2, "chief", "pick-up tightened")]
        first = store.comments()[1]
    assert (first.action, first.time, first.wall_time) == (
        "acknowledge", 7.0, "2026-12-15T09:00:00.000Z")
    with Store(tmp_path / "vessel.db") as reopened:
        assert [c.text for c in reopened.comments()] == [
            "pick-up loose", "checking", "pick-up tightened"]


def test_a_store_of_the_second_schema_gains_the_comments_of_its_journal(tmp_path: Path) -> None:
    from dpfdi.store.sqlite import APPLICATION_ID, MIGRATIONS

    manager, _ = alarm_history()
    path = tmp_path / "old.db"
    connection = sqlite3.connect(path)
    for statement in (*MIGRATIONS[0], *MIGRATIONS[1]):
        connection.execute(statement)
    for alarm in manager.alarms():
        record = alarm.to_dict()
        del record["shelved_until_clear"]  # a column of the fourth schema
        connection.execute(f"INSERT INTO alarms ({', '.join(record)}) VALUES "
                           f"({', '.join('?' * len(record))})", tuple(record.values()))
    journal = [  # as the second schema's dpfdi wrote them: a comment, an acknowledgment
        {"action": "comment", "alarm_id": 2, "operator": "dpo", "comment": "pick-up loose"},
        {"action": "acknowledge", "operator": "chief", "comment": " checking ",
         "transition": {"alarm_id": 1}},
        {"action": "acknowledge", "operator": "chief", "comment": "",
         "transition": {"alarm_id": 3}},
        {"action": "comment", "alarm_id": 99, "operator": "dpo", "comment": "unknown alarm"},
    ]
    for number, data in enumerate(journal):
        connection.execute("INSERT INTO events (time, kind, source, message, data, wall_time) "
                           "VALUES (?, 'alarm', 'T1', 'note', ?, ?)",
                           (float(number), json.dumps(data), f"2026-12-15T09:0{number}:00Z"))
    connection.execute("PRAGMA user_version = 2")
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.commit()
    connection.close()
    with Store(path) as store:
        comments = [(c.alarm_id, c.time, c.wall_time, c.operator, c.text, c.action)
                    for c in store.comments()]
    assert comments == [
        (2, 0.0, "2026-12-15T09:00:00Z", "dpo", "pick-up loose", "comment"),
        (1, 1.0, "2026-12-15T09:01:00Z", "chief", "checking", "acknowledge"),
    ]


def test_a_store_of_the_third_schema_keeps_its_shelves_and_takes_one_shot_ones(
    tmp_path: Path,
) -> None:
    from dpfdi.store.sqlite import APPLICATION_ID, MIGRATIONS

    manager, _ = alarm_history()  # alarm 2 is shelved until 60 s
    path = tmp_path / "old.db"
    connection = sqlite3.connect(path)
    for statement in (statement for migration in MIGRATIONS[:3] for statement in migration):
        connection.execute(statement)
    for alarm in manager.alarms():
        record = alarm.to_dict()
        del record["shelved_until_clear"]  # as the third schema's dpfdi wrote them
        connection.execute(f"INSERT INTO alarms ({', '.join(record)}) VALUES "
                           f"({', '.join('?' * len(record))})", tuple(record.values()))
    connection.execute("PRAGMA user_version = 3")
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.commit()
    connection.close()
    with Store(path) as store:
        assert store.alarms() == manager.alarms()
        assert [(a.shelved_until, a.shelved_until_clear) for a in store.alarms()] == [
            (None, False), (60.0, False), (None, False)]
        manager.unshelve(2, operator="dpo", time=9.0)
        manager.shelve_until_clear(2, operator="dpo", time=10.0)
        store.save_alarm(manager.get(2))
    with Store(path) as reopened:
        assert reopened._pragma("user_version") == SCHEMA_VERSION
        shelved = reopened.alarm(2)
        assert shelved is not None and shelved == manager.get(2)
        assert (shelved.state.value, shelved.shelved_until, shelved.shelved_until_clear) == (
            "shelved", 10.0 + 12 * 3600.0, True)  # until it clears, at the latest 12 h


def test_a_transition_of_an_alarm_never_saved_is_refused(tmp_path: Path) -> None:
    _, transitions = alarm_history()
    with Store(tmp_path / "vessel.db") as store:
        with pytest.raises(StoreError, match="FOREIGN KEY"):
            store.record_transition(transitions[0])
        with pytest.raises(StoreError, match="FOREIGN KEY"), store.transaction():
            store.append_event(1.0, "process-change", "T1", "inside")
            store.record_transition(transitions[0])
        assert store.transitions() == [] and messages(store) == []


def test_a_replay_after_a_crash_writes_nothing_twice(tmp_path: Path) -> None:
    manager, transitions = alarm_history()

    def supervise(store: Store) -> list[int | None]:
        ids = [store.append_event(float(time), "range", "T1", f"sample {time}",
                                  dedupe_key=f"T1/range/{time}") for time in range(3)]
        ids.append(store.record_verdict(3.0, "T1", "healthy", dedupe_key="T1/verdict/3"))
        for alarm in manager.alarms():
            store.save_alarm(alarm)
        ids += [store.record_transition(t, dedupe_key=f"transition/{index}")
                for index, t in enumerate(transitions)]
        return ids

    with Store(tmp_path / "vessel.db") as store:
        first = supervise(store)
        assert None not in first
        assert supervise(store) == [None] * len(first)
        assert messages(store) == ["sample 0", "sample 1", "sample 2"]
        assert len(store.verdicts()) == 1 and without_wall_time(store.transitions()) == transitions
        assert store.append_event(9.0, "range", "T1", "no key") is not None
        assert store.append_event(9.0, "range", "T1", "no key") is not None
        assert len(store.events(kind="range")) == 5


def test_an_exception_inside_a_transaction_rolls_back_everything(tmp_path: Path) -> None:
    manager, _ = alarm_history()
    with Store(tmp_path / "vessel.db") as store:
        store.append_event(0.0, "process-change", "T1", "before")
        with pytest.raises(RuntimeError, match="supervisor crashed"), store.transaction():
            store.append_event(1.0, "process-change", "T1", "inside")
            store.save_alarm(manager.get(1))
            store.record_signals([(1.0, "T1", "ia", 1.0, "good", "measured")])
            store.save_state("checkpoint", {"time": 1.0}, time=1.0)
            raise RuntimeError("supervisor crashed")
        assert messages(store) == ["before"]
        assert store.alarms() == [] and store.signals() == []
        assert store.load_state("checkpoint") is None
        store.append_event(2.0, "process-change", "T1", "after")
        assert messages(store) == ["before", "after"]


def test_nested_transactions_commit_only_with_the_outermost(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    with Store(path) as store, Store(path) as reader:
        with store.transaction():
            store.append_event(1.0, "process-change", "T1", "outer")
            with store.transaction():
                store.append_event(2.0, "process-change", "T1", "inner")
            assert messages(reader) == []
            with pytest.raises(KeyError), store.transaction():
                store.append_event(3.0, "process-change", "T1", "undone")
                raise KeyError("inner failure")
            store.append_event(4.0, "process-change", "T1", "last")
            assert messages(reader) == []
        assert messages(reader) == ["outer", "inner", "last"]
        with pytest.raises(ValueError), store.transaction():
            with store.transaction():
                store.append_event(5.0, "process-change", "T1", "inner of a failed outer")
            raise ValueError("outer failure")
        assert messages(reader) == ["outer", "inner", "last"]


def test_a_second_connection_reads_while_the_first_writes(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    with Store(path) as writer, Store(path) as reader:
        writer.append_event(1.0, "process-change", "T1", "first")
        with writer.transaction():
            writer.append_event(2.0, "process-change", "T1", "second")
            assert messages(reader) == ["first"]
            assert messages(writer) == ["first", "second"]
            with Store(path) as late:
                assert messages(late) == ["first"]
        assert messages(reader) == ["first", "second"]


def test_a_file_that_is_not_a_sqlite_database_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "x.db"
    path.write_text("time,ia\n0.0,1.0\n")
    with pytest.raises(StoreError, match="not a SQLite database") as raised:
        Store(path)
    assert str(raised.value).startswith(f"{path}: ")
    assert f"schema version {SCHEMA_VERSION}" in str(raised.value)
    assert path.read_text() == "time,ia\n0.0,1.0\n"
    assert issubclass(StoreError, DpfdiError) and issubclass(StoreError, RuntimeError)


def test_a_store_of_a_newer_schema_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    Store(path).close()
    connection = sqlite3.connect(path)
    connection.execute("PRAGMA user_version = 99")
    connection.close()
    problem = (rf"schema version 99 is newer than this dpfdi reads \(version {SCHEMA_VERSION} "
               r"or older\)")
    with pytest.raises(StoreError, match=problem) as raised:
        Store(path)
    assert str(raised.value).startswith(f"{path}: ")


def test_another_applications_database_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.db"
    connection = sqlite3.connect(path)
    connection.execute("CREATE TABLE logbook (entry TEXT)")
    connection.commit()
    connection.close()
    with pytest.raises(StoreError, match="another application's SQLite database"):
        Store(path)
    connection = sqlite3.connect(path)
    assert connection.execute("PRAGMA user_version").fetchone()[0] == 0
    connection.close()


def test_an_empty_file_becomes_a_store(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    path.touch()
    with Store(path) as store:
        store.append_event(1.0, "process-change", "T1", "first")
    with Store(path) as store:
        assert messages(store) == ["first"]


def test_events_are_filtered_and_ordered_by_time_then_id(tmp_path: Path) -> None:
    with Store(tmp_path / "vessel.db") as store:
        store.append_event(5.0, "range", "T2", "e1")
        store.append_event(1.0, "sensor-fault", "T1", "e2")
        store.append_event(5.0, "sensor-fault", "T1", "e3")
        store.append_event(3.0, "range", "T1", "e4")
        assert messages(store) == ["e2", "e4", "e1", "e3"]
        assert [e.message for e in store.events(since=3.0, until=5.0)] == ["e4", "e1", "e3"]
        assert [e.message for e in store.events(kind="sensor-fault")] == ["e2", "e3"]
        assert [e.message for e in store.events(source="T1", until=3.0)] == ["e2", "e4"]
        assert [e.message for e in store.events(limit=2)] == ["e2", "e4"]
        assert store.events(limit=0) == []
        with pytest.raises(ConfigError, match="limit must be 0 or more, got -1"):
            store.events(limit=-1)
        store.record_verdict(4.0, "T1", "healthy")
        store.record_verdict(2.0, "T2", "ambiguous")
        assert [v.source for v in store.verdicts()] == ["T2", "T1"]
        assert [v.time for v in store.verdicts(source="T1")] == [4.0]
        assert [v.time for v in store.verdicts(status="ambiguous", since=1.0)] == [2.0]


def test_the_historian_replaces_a_sample_and_keeps_missing_values(tmp_path: Path) -> None:
    with Store(tmp_path / "vessel.db") as store:
        rows = [(float(t), source, "ia", 10.0 + t, "good", "measured")
                for t in range(3) for source in ("T2", "T1")]
        assert store.record_signals(rows) == 6
        assert store.record_signals([(1.0, "T1", "ia", math.nan, "bad", "substituted"),
                                     (1.0, "T1", "n", 30.0, "good", "estimated")]) == 2
        samples = store.signals(source="T1")
        assert [(s.time, s.variable) for s in samples] == [(0.0, "ia"), (1.0, "ia"), (2.0, "ia"),
                                                           (1.0, "n")]
        replaced = samples[1]
        assert math.isnan(replaced.value) and (replaced.quality, replaced.origin) == (
            "bad", "substituted")
        assert [s.source for s in store.signals(variable="ia", start=2.0, end=2.0)] == ["T1", "T2"]
        assert len(store.signals()) == 7
        with pytest.raises(StoreError, match="a signal sample is"):
            store.record_signals([(1.0, "T1", "ia", 1.0)])


def test_state_checkpoints_are_overwritten_and_loaded(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    with Store(path) as store:
        assert store.load_state("supervisor", default={"time": 0.0}) == {"time": 0.0}
        store.save_state("supervisor", {"time": 1.0, "sources": ["T1"]}, time=1.0)
        store.save_state("supervisor", {"time": 2.0, "sources": ["T1", "T2"]}, time=2.0)
        with pytest.raises(StoreError, match="state 'bad' cannot be stored as JSON"):
            store.save_state("bad", {"value": math.nan})
        with pytest.raises(StoreError, match="event data cannot be stored as JSON"):
            store.append_event(1.0, "range", "T1", "x", data={"when": object()})
    with Store(path) as store:
        assert store.load_state("supervisor") == {"time": 2.0, "sources": ["T1", "T2"]}
        assert store.load_state("bad") is None and messages(store) == []


CHILD = """
import sys
from pathlib import Path

from dpfdi.store import Store

store = Store(sys.argv[1])
store.append_event(1.0, "process-change", "T1", "committed", dedupe_key="committed")
store.save_state("checkpoint", {"time": 1.0}, time=1.0)
with store.transaction():
    store.append_event(2.0, "process-change", "T1", "uncommitted", dedupe_key="uncommitted")
    store.save_state("checkpoint", {"time": 2.0}, time=2.0)
    store.record_signals([(2.0, "T1", "ia", 1.5, "good", "measured")])
    Path(sys.argv[2]).write_text("inside the transaction")
    print("ready", flush=True)
    sys.stdin.read()
"""


def test_a_process_killed_inside_a_transaction_leaves_only_committed_data(
    tmp_path: Path,
) -> None:
    path, marker = tmp_path / "vessel.db", tmp_path / "inside.marker"
    source_directory = str(Path(dpfdi.__file__).resolve().parents[1])
    environment = {**os.environ, "PYTHONPATH": source_directory}
    process = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(marker)], env=environment,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert process.stdout is not None and process.stderr is not None
    try:
        line = process.stdout.readline()
        assert line == "ready\n", process.stderr.read()
        assert marker.read_text() == "inside the transaction"
        with Store(path) as reader:
            assert messages(reader) == ["committed"]
        os.kill(process.pid, signal.SIGKILL)
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()
        process.stdin.close()  # type: ignore[union-attr]
        process.stdout.close()
        process.stderr.close()
    assert process.returncode == -signal.SIGKILL
    with Store(path) as store:
        assert messages(store) == ["committed"]
        assert store.load_state("checkpoint") == {"time": 1.0}
        assert store.signals() == []
        assert store.append_event(2.0, "process-change", "T1", "replayed",
                                  dedupe_key="uncommitted") is not None
        assert store._connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with Store(path) as store:
        assert messages(store) == ["committed", "replayed"]
