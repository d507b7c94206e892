"""Events and alarms tables fit an 80-column terminal: one line per record, nothing cut."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from dpfdi.cli import app
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.alarms import AlarmManager, Priority
from dpfdi.tables import SHORT_STATES

runner = CliRunner()


@pytest.fixture()
def store(tmp_path: Path) -> Path:
    db = tmp_path / "vessel.db"
    manager = AlarmManager()
    message = ("active.armature_resistance: bias +0.00123 ohm (±0.0004 ohm), since t = 695.3 s; "
               "refined from a first estimate")
    for k, source in enumerate(("T1", "T2")):
        manager.activate(f"{source}/ia_r/sensor-fault", time=10.0 + k, source=source,
                         sensor="ia_r", kind="sensor-fault", priority=Priority.HIGH,
                         message=message)
    manager.acknowledge(1, operator="J. Smith", time=20.0, wall_time="2026-01-02T03:04:05.678Z")
    with Store(db) as opened:
        for alarm in manager.alarms():
            opened.save_alarm(alarm)
        opened.append_event(10.0, "fault-estimate", "T1", message, sensor="ia_r",
                            wall_time="2026-01-02T03:04:00.000Z")
        opened.append_event(11.0, "state", "T2", "supervising → fault-detected: twins ia|ia_r "
                            "inconsistent (mean test)", wall_time="2026-01-02T03:04:01.000Z")
    return db


def lines_of(*args: str | Path) -> list[str]:
    result = runner.invoke(app, [str(a) for a in args], env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    return result.stdout.splitlines()


def test_alarms_fit_80_columns_with_short_states(store: Path) -> None:
    lines = lines_of("alarms", "--db", store)
    assert len(lines) == 7  # title, header, two alarms and their messages, the legend
    header, first, message, second, _, legend = lines[1:]
    assert max(len(header), len(first), len(second)) <= 80
    assert message == "    active.armature_resistance: bias +0.00123 ohm (±0.0004 ohm), since t" \
        " = 695.3 s; refined from a first estimate"
    assert "acked" in first and "unack" in second and "…" not in "".join(lines)
    assert "J. Smith 03:04:05" in first and "T1.ia_r" in first and "T2.ia_r" in second
    assert legend == "states: unack = active-unacknowledged, acked = active-acknowledged"
    assert all(len(short) <= 10 for short in SHORT_STATES.values())


def test_events_fit_80_columns_one_line_each(store: Path) -> None:
    title, header, *rows = lines_of("events", "--db", store)
    assert title.endswith("wall clock UTC 2026-01-02")
    assert len(rows) == 2 and header.index("message") <= 80 - 35
    assert rows[0].split()[:4] == ["10.0", "03:04:00", "fault-estimate", "T1.ia_r"]
    assert rows[1].endswith("twins ia|ia_r inconsistent (mean test)")


def test_wide_tables_show_full_states_and_iso_times(store: Path) -> None:
    alarms = "\n".join(lines_of("alarms", "--db", store, "--wide"))
    assert "active-acknowledged" in alarms and "2026-01-02T03:04:05.678Z" in alarms
    events = "\n".join(lines_of("events", "--db", store, "--wide"))
    assert "2026-01-02T03:04:00.000Z" in events


def test_a_single_source_is_not_repeated_on_every_row(store: Path, tmp_path: Path) -> None:
    db = tmp_path / "one.db"
    with Store(db) as opened:
        opened.append_event(1.0, "state", "DP thruster", "a message")
    header = lines_of("events", "--db", db)[1]
    assert "source" not in header
    assert "source" in lines_of("events", "--db", db, "--wide")[1]


def test_a_vessels_only_alarm_still_names_its_thruster(tmp_path: Path) -> None:
    db = tmp_path / "vessel.db"
    manager = AlarmManager()
    manager.activate("T2/n/sensor-fault", time=5.0, source="T2", sensor="n",
                     kind="sensor-fault", priority=Priority.HIGH, message="n: drift")
    with Store(db) as opened:
        opened.save_alarm(manager.alarms()[0])
        for source in ("T1", "T2"):
            opened.append_event(0.0, "state", source, "a valid model is loaded")
    first = lines_of("alarms", "--db", db)[2]
    assert first.split()[:4] == ["1", "high", "unack", "T2.n"]


def test_the_isolability_reasons_are_one_line_each() -> None:
    lines = lines_of("isolability")
    assert lines[1].split() == ["sensor", "groups", "detectable", "isolable"]
    reasons = lines[3::2]
    assert len(reasons) == 7 and all(line.startswith("    ") for line in reasons)
    assert reasons[-1].strip().startswith("the torque set-point is the command")
    assert all(len(line) <= 80 for line in [lines[1], *lines[2::2]])


def test_the_verdicts_times_are_not_broken_across_lines(tmp_path: Path) -> None:
    step, model, run = tmp_path / "step.csv", tmp_path / "model.json", tmp_path / "run.csv"
    assert runner.invoke(app, ["simulate", "--out", str(step), "--seed", "1"]).exit_code == 0
    assert runner.invoke(app, ["identify", str(step), "--out", str(model)]).exit_code == 0
    assert runner.invoke(app, ["simulate", "--out", str(run), "--duration", "200", "--seed", "2",
                               "--fault", "ia_r:bias=200@120"]).exit_code == 0
    lines = lines_of("diagnose", run, "--model", model)
    times = next(line for line in lines if line.startswith("detected at"))
    assert times.startswith("detected at t = 120.") and times.endswith(" s")
    assert ", isolated at t = " in times
    assert "status: isolated — faulty group MVa', faulty device ia_r" in lines
