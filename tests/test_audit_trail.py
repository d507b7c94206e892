"""The alarm and its audit trail: the best estimate in the alarm, clocks, answerable verdicts."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from dpfdi.cli import app
from dpfdi.configuration import THRUSTER
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response
from dpfdi.rules.decision import Decision
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources import write_recording
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.alarms import AlarmManager, AlarmState, Priority
from dpfdi.supervisor.events import Event
from dpfdi.supervisor.scheduler import Phase, Supervisor, SupervisorOptions

ISO_UTC = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$")
OPTIONS = SupervisorOptions(confirmation_time=30.0)


def feed(supervisor: Supervisor, table: pd.DataFrame, start: float = -1.0,
         until: float | None = None) -> list[Event]:
    for record in table.to_dict("records"):
        if record["time"] <= start:
            continue
        if until is not None and record["time"] > until:
            break
        supervisor.step(float(record["time"]), record)
    return supervisor.drain()


@pytest.fixture(scope="module")
def biased(supervision_run: Response) -> pd.DataFrame:
    return measure(supervision_run, [parse_fault("ia_r:bias=200@100")], seed=5)


def test_the_alarm_carries_the_refined_estimate(
    model: IdentifiedModel, biased: pd.DataFrame
) -> None:
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, biased)
    refined = next(e for e in events if e.kind == "fault-estimate")
    alarm = supervisor.alarms.alarms()[0]
    assert alarm.message == refined.message.removeprefix("refined: ")
    history = [e for e in events if e.kind == "alarm"]
    assert [e.data["transition"]["to_state"] for e in history] == [
        "active-unacknowledged", "active-unacknowledged"]
    assert history[1].message == refined.message and history[1].time == refined.time


def test_a_repeated_verdict_after_an_acknowledgment_can_be_acknowledged(
    model: IdentifiedModel, biased: pd.DataFrame, monkeypatch: pytest.MonkeyPatch
) -> None:
    supervisor = _ambiguous_supervisor(model, Decision("ambiguous", group=2), monkeypatch)
    feed(supervisor, biased, until=110.0)
    assert supervisor.phase is Phase.AWAITING_REPAIR
    alarm_id = supervisor.alarms.alarms()[0].id
    supervisor.acknowledge(alarm_id, operator="J. Smith", time=110.0)
    # The repair did not help: the fault is still there and the same verdict comes again.
    events = feed(supervisor, biased, start=110.0, until=120.0)
    assert [e.kind for e in events].count("verdict") == 1
    moves = [e.data["transition"]["to_state"] for e in events if e.kind == "alarm"]
    assert moves == ["active-acknowledged", "active-unacknowledged"]
    assert supervisor.phase is Phase.AWAITING_REPAIR
    assert supervisor.alarms.get(alarm_id).state is AlarmState.UNACKNOWLEDGED
    supervisor.acknowledge(alarm_id, operator="J. Smith", time=120.0)
    assert supervisor.phase is Phase.SAFE_CHECK


def test_an_acknowledged_alarm_is_annunciated_again_only_for_a_new_verdict() -> None:
    manager = AlarmManager()
    described = dict(source="T1", sensor="ia_r", kind="sensor-fault", priority=Priority.HIGH,
                     message="ia_r: bias")
    manager.activate("T1/ia_r/sensor-fault", time=1.0, **described)
    manager.acknowledge(1, operator="dpo", time=2.0)
    assert manager.activate("T1/ia_r/sensor-fault", time=3.0, **described) == []
    again = manager.activate("T1/ia_r/sensor-fault", time=4.0, repeat=True, **described)
    assert [(t.from_state, t.to_state, t.reason) for t in again] == [
        (AlarmState.ACKNOWLEDGED, AlarmState.UNACKNOWLEDGED, "raised again: ia_r: bias")]
    assert manager.get(1).acknowledged_by is None


def _ambiguous_supervisor(model: IdentifiedModel, decision: Decision,
                          monkeypatch: pytest.MonkeyPatch) -> Supervisor:
    import dpfdi.supervisor.scheduler as scheduler

    monkeypatch.setattr(scheduler, "decide", lambda *args, **kwargs: decision)
    if hasattr(scheduler.Monitor, "several_faults"):
        monkeypatch.setattr(scheduler.Monitor, "several_faults", lambda self: None)
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    return supervisor


def test_an_ambiguous_alarm_names_the_known_groups_devices(
    model: IdentifiedModel, biased: pd.DataFrame, monkeypatch: pytest.MonkeyPatch
) -> None:
    supervisor = _ambiguous_supervisor(model, Decision("ambiguous", group=2), monkeypatch)
    feed(supervisor, biased, until=130.0)
    message = supervisor.alarms.alarms()[0].message
    named = message.removeprefix("sensor fault, device not isolable (candidates: ")
    assert named != message and "unknown" not in message
    assert set(named.rstrip(")").split(", ")) <= set(THRUSTER.instruments)


def test_an_isolation_without_an_estimate_says_so(
    model: IdentifiedModel, biased: pd.DataFrame, monkeypatch: pytest.MonkeyPatch
) -> None:
    import dpfdi.supervisor.scheduler as scheduler

    monkeypatch.setattr(scheduler, "estimate_fault", lambda *args, **kwargs: None)
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    feed(supervisor, biased, until=130.0)
    message = supervisor.alarms.alarms()[0].message
    assert message == "ia_r: sensor fault, type and size not estimated"


def test_events_transitions_and_acknowledgments_carry_both_clocks(
    model: IdentifiedModel, biased: pd.DataFrame, tmp_path: Path
) -> None:
    csv, saved, db = tmp_path / "run.csv", tmp_path / "model.json", tmp_path / "vessel.db"
    write_recording(biased.iloc[:1400], csv)
    model.save(saved)
    runner = CliRunner()
    assert runner.invoke(app, ["run", "--source", f"csv:{csv}", "--model", str(saved),
                               "--db", str(db)]).exit_code == 0
    with Store(db) as store:
        checkpoint_time = store.state_time("supervisor")
    acknowledged = runner.invoke(app, ["ack", "1", "--operator", "J. Smith", "--db", str(db)])
    assert acknowledged.exit_code == 0, acknowledged.output
    with Store(db) as store:
        events = store.events()
        transitions = store.transitions()
        alarm = store.alarms()[0]
    assert all(ISO_UTC.match(e.wall_time or "") for e in events)
    assert all(ISO_UTC.match(t.wall_time or "") for t in transitions)
    ack = events[-1]
    assert ack.message == "J. Smith acknowledged alarm 1"
    # At the stream time the operator acted (the store's clock), not the alarm's raise time.
    assert alarm.raised_at is not None and checkpoint_time is not None
    assert ack.time == alarm.acknowledged_at == checkpoint_time > alarm.raised_at + 30.0
    assert alarm.acknowledged_wall_time == ack.wall_time == transitions[-1].wall_time
    assert alarm.acknowledged_wall_time in acknowledged.output
    # A resumed run applies the queued acknowledgment and keeps the operator's clocks.
    write_recording(biased.iloc[:1500], csv)
    assert runner.invoke(app, ["run", "--source", f"csv:{csv}", "--model", str(saved),
                               "--db", str(db)]).exit_code == 0
    with Store(db) as store:
        after = store.alarms()[0]
    assert (after.acknowledged_at, after.acknowledged_wall_time) == (
        alarm.acknowledged_at, alarm.acknowledged_wall_time)
    table = runner.invoke(app, ["events", "--db", str(db), "--wide"]).output
    assert ack.wall_time is not None and ack.wall_time in table
    alarms = runner.invoke(app, ["alarms", "--db", str(db), "--wide"]).output
    assert alarm.acknowledged_wall_time is not None and alarm.acknowledged_wall_time in alarms


def test_a_store_of_the_first_schema_gains_the_wall_clock_columns(tmp_path: Path) -> None:
    import sqlite3

    from dpfdi.store.sqlite import APPLICATION_ID, MIGRATIONS

    path = tmp_path / "old.db"
    connection = sqlite3.connect(path)
    for statement in MIGRATIONS[0]:
        connection.execute(statement)
    connection.execute("INSERT INTO events (time, kind, source, message) VALUES "
                       "(1.0, 'state', 'T1', 'written by the first schema')")
    connection.execute("PRAGMA user_version = 1")
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.commit()
    connection.close()
    with Store(path) as store:
        store.append_event(2.0, "state", "T1", "written now")
        old, new = store.events()
    assert old.wall_time is None and new.wall_time is not None
    assert ISO_UTC.match(new.wall_time)
