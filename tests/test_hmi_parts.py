"""The operator station's parts without a browser: alarm list, actions, users, commands."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from dpfdi.application.commands import (
    COMMANDS_KEY,
    IDLE_SHELVES_KEY,
    apply_command,
    expire_idle_shelves,
    record_action,
)
from dpfdi.cli import app
from dpfdi.errors import ConfigError
from dpfdi.hmi import Role, Users, add_user, parse_bind
from dpfdi.hmi.security import LoginLimiter
from dpfdi.hmi.views import ALARM_SORTS, HIDDEN_STATES, alarm_rows
from dpfdi.store import Store
from dpfdi.supervisor import AlarmManager, AlarmState, Priority
from dpfdi.supervisor.alarms import STANDING_STATES, Alarm, AlarmError


def _alarm(index: int, state: AlarmState, priority: Priority, raised: float) -> Alarm:
    return Alarm(index, f"T{index % 3}/s{index}/sensor-fault", f"T{index % 3}", f"s{index}",
                 "sensor-fault", priority, state, state is not AlarmState.NORMAL,
                 f"alarm {index}", raised, None, None, None, raised)


alarms = st.lists(
    st.tuples(st.sampled_from(list(AlarmState)), st.sampled_from(list(Priority)),
              st.floats(0, 1e5, allow_nan=False)), max_size=20,
).map(lambda rows: [_alarm(i + 1, *row) for i, row in enumerate(rows)])


@settings(max_examples=60, deadline=None)
@given(alarms, st.sampled_from(ALARM_SORTS), st.booleans(),
       st.sampled_from([None, *[s.value for s in AlarmState]]),
       st.sampled_from([None, "T0", "T1"]), st.sampled_from([None, "s1", "s2"]))
def test_the_alarm_list_shows_each_matching_alarm_once_in_its_section_and_order(
    every: list[Alarm], sort: str, descending: bool, state: str | None, source: str | None,
    sensor: str | None,
) -> None:
    active, hidden, normal = alarm_rows(every, sort=sort, descending=descending, state=state,
                                        source=source, sensor=sensor, show_normal=True)
    matching = [a for a in every if (state is None or a.state.value == state)
                and (source is None or a.source == source)
                and (sensor is None or a.sensor == sensor)]
    assert sorted(a.id for a in active + hidden + normal) == sorted(a.id for a in matching)
    assert all(a.state in STANDING_STATES for a in active)
    assert all(a.state in HIDDEN_STATES for a in hidden)
    assert all(a.state is AlarmState.NORMAL for a in normal)
    if sort == "id":
        ids = [a.id for a in active]
        assert ids == sorted(ids, reverse=descending)


def _store_with_alarms(path: Path) -> Store:
    manager = AlarmManager()
    for key, sensor in (("T1/ia_r/sensor-fault", "ia_r"), ("T1/n/range", "n")):
        manager.activate(key, time=10.0, source="T1", sensor=sensor, kind="sensor-fault",
                         priority=Priority.HIGH, message=f"{sensor} faulty")
    store = Store(path)
    for alarm in manager.alarms():
        store.save_alarm(alarm)
    return store


def _everything(store: Store) -> tuple[object, ...]:
    return (store.alarms(), store.transitions(), store.events(),
            store.load_state(COMMANDS_KEY), store.load_state(IDLE_SHELVES_KEY))


def test_an_action_on_several_alarms_is_all_or_none(tmp_path: Path) -> None:
    with _store_with_alarms(tmp_path / "v.db") as store:
        before = _everything(store)
        with pytest.raises(AlarmError, match="no alarm 99"):
            record_action(store, "acknowledge", [1, 99], "jsmith", comment="checked")
        second = store.alarm(2)
        assert second is not None
        store.save_alarm(dataclasses.replace(second, state=AlarmState.ACKNOWLEDGED))
        middle = _everything(store)
        with pytest.raises(AlarmError, match="already acknowledged"):
            record_action(store, "acknowledge", [1, 2], "jsmith")
        assert _everything(store) == middle != before
        transitions = record_action(store, "acknowledge", [1], "jsmith", comment="checked",
                                    role="operator")
        assert [t.to_state for t in transitions] == [AlarmState.ACKNOWLEDGED]
        assert store.alarm(1).acknowledged_by == "jsmith"  # type: ignore[union-attr]
        [command] = store.load_state(COMMANDS_KEY)
        assert command["action"] == "acknowledge" and command["comment"] == "checked"
        event = store.events(kind="alarm")[-1]
        assert event.data["operator"] == "jsmith" and event.data["role"] == "operator"


def test_out_of_service_and_back_and_the_refusals_of_each_state(tmp_path: Path) -> None:
    with _store_with_alarms(tmp_path / "v.db") as store:
        record_action(store, "remove-from-service", [1], "chief", comment="sensor replaced")
        assert store.alarm(1).state is AlarmState.OUT_OF_SERVICE  # type: ignore[union-attr]
        before = _everything(store)
        for action in ("acknowledge", "shelve", "remove-from-service", "unshelve"):
            with pytest.raises(AlarmError):
                record_action(store, action, [1], "chief", comment="x", duration=10.0)
        assert _everything(store) == before
        record_action(store, "return-to-service", [1], "chief")
        assert store.alarm(1).state is AlarmState.UNACKNOWLEDGED  # type: ignore[union-attr]
        with pytest.raises(AlarmError, match="unknown alarm action"):
            record_action(store, "delete", [1], "chief")


def test_a_shelf_made_with_no_supervisor_running_ends_by_the_wall_clock(
    tmp_path: Path,
) -> None:
    with _store_with_alarms(tmp_path / "v.db") as store:
        record_action(store, "shelve", [1], "chief", comment="trial", duration=30.0, live=False)
        assert store.alarm(1).state is AlarmState.SHELVED  # type: ignore[union-attr]
        assert store.transitions(1)[-1].reason == "shelved until 40 s: trial"
        end = float(store.load_state(IDLE_SHELVES_KEY)["1"])
        assert expire_idle_shelves(store, wall_now=end - 1.0) == []
        [returned] = expire_idle_shelves(store, wall_now=end)
        assert returned.to_state is AlarmState.UNACKNOWLEDGED
        assert store.alarm(1).state is AlarmState.UNACKNOWLEDGED  # type: ignore[union-attr]
        assert all(c["action"] != "shelve" for c in store.load_state(COMMANDS_KEY))
        assert store.load_state(IDLE_SHELVES_KEY) == {}


def test_a_queued_shelve_is_applied_by_the_supervisor_and_expires_there() -> None:
    class Running:
        alarms = AlarmManager()
        emitted: list[tuple[float, str]] = []

        def emit(self, time: float, kind: str, message: str, **extra: object) -> None:
            self.emitted.append((time, message))

    running = Running()
    running.alarms.activate("T1/ia_r/sensor-fault", time=5.0, source="T1", sensor="ia_r",
                            kind="sensor-fault", priority=Priority.HIGH, message="ia_r")
    apply_command(running, {"action": "shelve", "alarm_id": 1, "operator": "chief",
                            "duration": 10.0}, 20.0)
    assert running.alarms.get(1).shelved_until == 30.0
    from dpfdi.application.commands import expire_shelves

    expire_shelves(running, 29.0)
    assert running.alarms.get(1).state is AlarmState.SHELVED and not running.emitted
    expire_shelves(running, 30.0)
    assert running.alarms.get(1).state is AlarmState.UNACKNOWLEDGED
    assert running.emitted == [(30.0, "shelf expired at 30 s")]


def test_users_keep_only_argon2_hashes_and_verify_passwords(tmp_path: Path) -> None:
    path = tmp_path / "users.toml"
    add_user(path, "jsmith", "operator", "correct horse")
    add_user(path, "chief", "engineer", "battery staple")
    assert "correct horse" not in path.read_text() and "$argon2id$" in path.read_text()
    users = Users.load(path)
    assert users.verify("jsmith", "correct horse").role is Role.OPERATOR  # type: ignore
    assert users.verify("jsmith", "battery staple") is None
    assert users.verify("nobody", "correct horse") is None
    assert not users.get("jsmith").may(engineer_only=True)  # type: ignore[union-attr]
    assert users.get("chief").may(engineer_only=True)  # type: ignore[union-attr]


@pytest.mark.parametrize(("text", "message"), [
    ('[users.x]\nrole = "captain"\npassword = "$argon2id$x"\n', "users.x.role: expected"),
    ('[users.x]\nrole = "operator"\npassword = "plain"\n', "users.x.password: expected"),
    ('[users."bad name"]\nrole = "operator"\n', "a name is letters"),
    ("users = [", "not valid TOML"),
])
def test_a_malformed_users_file_is_one_error_naming_file_and_field(
    tmp_path: Path, text: str, message: str,
) -> None:
    path = tmp_path / "users.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as raised:
        Users.load(path)
    assert str(raised.value).startswith(str(path))


def test_failed_logins_are_limited_per_name_and_client() -> None:
    from fastapi import HTTPException

    limiter = LoginLimiter(attempts=3, window=3600.0)
    for _ in range(3):
        limiter.check("user:jsmith", "client:a")
        limiter.failed("user:jsmith", "client:a")
    with pytest.raises(HTTPException) as raised:
        limiter.check("user:jsmith", "client:b")
    assert raised.value.status_code == 429
    limiter.check("user:chief", "client:b")


@pytest.mark.parametrize(("arguments", "message"), [
    (["hmi", "--db", "missing.db"], "missing.db: no such store"),
    (["hmi", "--db", "{db}", "--bind", "localhost"], "expected HOST:PORT"),
    (["hmi", "--db", "{db}", "--bind", "127.0.0.1:70000"], "port must be 0 to 65535"),
    (["hmi", "--db", "{db}", "--users", "{db}"], "not a users file"),
    (["hmi", "--db", "{db}", "--session-lifetime", "0"], "must be positive"),
    (["hmi-user", "{users}", "bob", "--role", "captain", "--password-stdin"],
     "expected operator or engineer"),
    (["hmi-user", "{users}", "bob", "--password-stdin"], "at least 8 characters"),
])
def test_bad_station_options_are_one_line_and_exit_2(
    tmp_path: Path, arguments: list[str], message: str,
) -> None:
    db = tmp_path / "v.db"
    Store(db).close()
    filled = [a.format(db=db, users=tmp_path / "users.toml") for a in arguments]
    result = CliRunner().invoke(app, filled, input="short\n")
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output


def test_bind_addresses() -> None:
    assert parse_bind("0.0.0.0:8080") == ("0.0.0.0", 8080)
    assert parse_bind("[::1]:0") == ("::1", 0)


def test_the_overview_of_a_vessel_reads_each_thruster_from_the_store(tmp_path: Path) -> None:
    from dpfdi.configuration import default_config
    from dpfdi.hmi.views import journal, overview

    config = default_config()
    system = config.system()
    with Store(tmp_path / "vessel.db") as store:
        for source in ("T1", "T2"):
            store.append_event(0.0, "state", source, "identifying → safe-check",
                               data={"state": "safe-check"})
            store.append_event(60.0, "state", source, "safe-check → supervising",
                               data={"state": "supervising"})
        store.append_event(700.5, "evidence", "T2", "pair MVa|MVr: mean test alarmed",
                           data={"evidence": {"kind": "pair", "key": "MVa|MVr"}})
        store.append_event(700.5, "state", "T2", "supervising → fault-detected",
                           data={"state": "fault-detected"})
        matrix = [[1, 0, 1, 1], [0, 1, 0, 0], [1, 0, 1, 1], [1, 0, 1, 1]]
        store.append_event(702.0, "verdict", "T2", "isolated n: bias +0.05 rev/s", sensor="n",
                           data={"status": "isolated", "faulty_device": "n", "matrix": matrix,
                                 "fault_type": "bias", "fault_parameters": {
                                     "size": {"value": 0.05, "low": 0.049, "high": 0.051}}})
        store.append_event(702.0, "state", "T2", "fault-detected → awaiting-repair",
                           data={"state": "awaiting-repair"})
        store.record_signals([
            (702.0, "vessel", "T2.shaft_speed", 0.69, "good", "n_r"),
            (702.0, "T2", "sensor:n", 0.74, "raw", "instrument"),
            (702.0, "T2", "sensor:n_r", 0.69, "raw", "instrument"),
            (702.0, "vessel", "T1.shaft_speed", 0.83, "good", "n+n_r"),
        ])
        store.save_state("supervisor", {}, time=702.0)
        units = {i.name: i.unit for i in config.instruments}
        tiles = {tile.source: tile for tile in overview(store, system, units)}
        early = journal(store, since=50.0, until=701.0, source="T2")
    assert set(tiles) == {"T1", "T2"}
    assert tiles["T1"].phase == "supervising" and tiles["T1"].fault is None
    assert all(all(row) for row in tiles["T1"].matrix)
    faulted = tiles["T2"]
    assert faulted.phase == "awaiting-repair" and faulted.matrix == matrix
    assert faulted.fault is not None and faulted.fault["device"] == "n"
    assert faulted.fault["size"] == 0.05 and faulted.fault["unit"] == "rev/s"
    speed = {i.name: i for i in faulted.instruments if i.variable == "shaft_speed"}
    assert speed["n"].faulty and not speed["n_r"].faulty
    assert (speed["n"].value, speed["n"].twin, speed["n"].twin_value) == (0.74, "n_r", 0.69)
    assert (speed["n"].validated, speed["n"].quality) == (0.69, "good")
    assert [e.kind for e in early] == ["state", "evidence", "state"]


def test_an_instrument_without_a_twin_is_on_its_tile_without_a_validated_value(
    tmp_path: Path,
) -> None:
    from dpfdi.configuration import example_config
    from dpfdi.hmi.views import overview

    config = example_config("pump")
    system = config.system()
    with Store(tmp_path / "pump.db") as store:
        store.append_event(0.0, "state", "pump", "identifying → safe-check",
                           data={"state": "safe-check"})
        store.record_signals([(5.0, "pump", "sensor:i", 12.5, "raw", "instrument")])
        store.save_state("supervisor", {}, time=5.0)
        [tile] = overview(store, system, {i.name: i.unit for i in config.instruments})
    shown = {i.name: i for i in tile.instruments}
    assert set(shown) == set(system.instruments)
    assert shown["i"].value == 12.5 and shown["i"].quality == "not validated"
    assert shown["i"].twin is None
