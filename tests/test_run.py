"""`dpfdi run` end to end in real processes: the store, acknowledgment, and SIGKILL resume."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.diagnosis import diagnose
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources import read_recording, write_recording
from dpfdi.store.sqlite import Store


def dpfdi(*args: str | Path, check: bool = False) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        [sys.executable, "-m", "dpfdi", *map(str, args)],
        capture_output=True, text=True, timeout=1200, check=False,
    )
    if check:
        assert result.returncode == 0, result.stderr
    return result


@pytest.fixture(scope="module")
def recording(
    tmp_path_factory: pytest.TempPathFactory, model: IdentifiedModel, supervision_run: Response
) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("run")
    paths = {"csv": folder / "paper.csv", "model": folder / "model.json"}
    table = measure(supervision_run, [parse_fault("ia_r:bias=200@120")], seed=21)
    write_recording(table, paths["csv"])
    model.save(paths["model"])
    return paths


def stored(db: Path) -> tuple[list[tuple[float, str, str]], list[tuple[int, str, str | None]]]:
    with Store(db) as store:
        events = [(e.time, e.kind, e.message) for e in store.events()]
        alarms = [(a.id, a.state.value, a.acknowledged_by) for a in store.alarms()]
    return events, alarms


def test_replaying_the_paper_scenario_gives_the_diagnose_verdict(
    recording: dict[str, Path], tmp_path: Path
) -> None:
    db = tmp_path / "vessel.db"
    dpfdi("run", "--source", f"csv:{recording['csv']}", "--model", recording["model"],
          "--db", db, check=True)
    batch = diagnose(read_recording(recording["csv"]), IdentifiedModel.load(recording["model"]),
                     THRUSTER)
    with Store(db) as store:
        verdicts = store.verdicts()
        mode = sqlite3.connect(db).execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"
    assert len(verdicts) == 1
    online = verdicts[0]
    assert (online.status, online.faulty_group, online.faulty_device, online.fault_type) == (
        batch.status, batch.faulty_group, batch.faulty_device, batch.fault.kind if batch.fault
        else None)


def test_alarm_acknowledgment_and_events_query(recording: dict[str, Path], tmp_path: Path) -> None:
    db = tmp_path / "vessel.db"
    dpfdi("run", "--source", f"csv:{recording['csv']}", "--model", recording["model"],
          "--db", db, check=True)
    standing = [json.loads(line) for line in dpfdi("alarms", "--db", db, "--json",
                                                    check=True).stdout.splitlines()]
    assert [(a["sensor"], a["state"], a["priority"]) for a in standing] == [
        ("ia_r", "active-unacknowledged", "high")]
    result = dpfdi("ack", str(standing[0]["id"]), "--operator", "J. Smith", "--db", db, check=True)
    assert "acknowledged by J. Smith" in result.stdout
    again = dpfdi("ack", str(standing[0]["id"]), "--operator", "J. Smith", "--db", db)
    assert again.returncode == 2 and "already acknowledged" in again.stderr
    alarms = [json.loads(line) for line in dpfdi("alarms", "--db", db, "--json",
                                                  check=True).stdout.splitlines()]
    assert alarms[0]["state"] == "active-acknowledged"
    assert alarms[0]["acknowledged_by"] == "J. Smith"
    events = [json.loads(line) for line in dpfdi("events", "--db", db, "--json",
                                                  check=True).stdout.splitlines()]
    kinds = [e["kind"] for e in events]
    assert kinds.count("verdict") == 1 and "state" in kinds and "fault-estimate" in kinds
    assert any(e["kind"] == "alarm" and "J. Smith acknowledged" in e["message"] for e in events)
    table = dpfdi("events", "--db", db, "--kind", "verdict", check=True).stdout
    assert "ia_r" in table and "bias" in table


def test_sigkill_in_the_middle_of_a_replay_loses_nothing(
    recording: dict[str, Path], tmp_path: Path
) -> None:
    whole = tmp_path / "whole.db"
    dpfdi("run", "--source", f"csv:{recording['csv']}", "--model", recording["model"],
          "--db", whole, check=True)
    killed = tmp_path / "killed.db"
    command = [sys.executable, "-m", "dpfdi", "run", "--source", f"csv:{recording['csv']}",
               "--model", str(recording["model"]), "--db", str(killed), "--speed", "100",
               "--json-events"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    # Kill it right after the verdict is committed, before the replay ends.
    for line in process.stdout:
        if json.loads(line)["kind"] == "verdict":
            break
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=1200)
    assert process.returncode == -signal.SIGKILL
    with Store(killed) as store:
        position = store.load_state("supervisor")["position"]
    assert 0 < position < 3000
    resumed = dpfdi("run", "--source", f"csv:{recording['csv']}", "--model", recording["model"],
                    "--db", killed, check=True)
    assert f"resumed after {position}" in resumed.stdout
    assert stored(killed) == stored(whole)


def test_bad_input_to_run_is_one_line_and_exit_2(
    recording: dict[str, Path], tmp_path: Path
) -> None:
    lines = recording["csv"].read_text().splitlines()
    no_speed = tmp_path / "no_n.csv"
    no_speed.write_text("\n".join(",".join(line.split(",")[:-1]) for line in lines) + "\n")
    cases = [
        (("--source", f"csv:{no_speed}"), "missing column 'n_r'"),
        (("--source", "ftp:somewhere"), "unknown kind 'ftp'"),
        (("--source", f"csv:{recording['csv']}", "--speed", "fast"), "expected max, realtime"),
        (("--source", f"csv:{tmp_path / 'absent.csv'}"), "cannot read"),
    ]
    for arguments, message in cases:
        result = dpfdi("run", *arguments, "--model", recording["model"], "--db", tmp_path / "x.db")
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr


def test_unreadable_cells_are_no_reading_and_reported(
    recording: dict[str, Path], tmp_path: Path
) -> None:
    lines = recording["csv"].read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[500].split(",")
    cells[header.index("va")] = "n/a"
    lines[500] = ",".join(cells)
    damaged = tmp_path / "damaged.csv"
    damaged.write_text("\n".join(lines) + "\n")
    db = tmp_path / "vessel.db"
    result = dpfdi("run", "--source", f"csv:{damaged}", "--model", recording["model"],
                   "--db", db, check=True)
    assert "1 data warning;" in result.stdout
    warnings = [json.loads(line) for line in dpfdi("events", "--db", db, "--kind", "warning",
                                                    "--json", check=True).stdout.splitlines()]
    assert any("row 501, column 'va'" in w["message"] for w in warnings)


def test_parquet_replay_and_validated_signal_columns(
    recording: dict[str, Path], tmp_path: Path
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = read_recording(recording["csv"])
    parquet = tmp_path / "paper.parquet"
    pq.write_table(pa.Table.from_pandas(table), parquet)
    signals = tmp_path / "signals.csv"
    db = tmp_path / "vessel.db"
    dpfdi("run", "--source", f"parquet:{parquet}", "--model", recording["model"], "--db", db,
          "--signals", signals, check=True)
    with Store(db) as store:
        assert [v.faulty_device for v in store.verdicts()] == ["ia_r"]
        historian = store.signals(variable="armature_current")
    assert 250 <= len(historian) <= 310  # 1 Hz of a 300 s replay
    lines = signals.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:4] == ["time", "armature_current", "armature_current.quality",
                          "armature_current.origin"]
    assert len(lines) == 3001
    late = dict(zip(header, lines[-1].split(","), strict=True))
    assert late["armature_current.origin"] == "ia"  # the faulty ia_r is left out
    assert late["shaft_speed.quality"] == "good"


def test_the_vessel_is_supervised_live_and_alarms_name_the_thruster(
    model: IdentifiedModel, tmp_path: Path
) -> None:
    model.save(tmp_path / "model.json")
    db = tmp_path / "vessel.db"
    # Two of the vessel's four thrusters watched (tests/test_station_keeping.py watches all).
    dpfdi("run", "--source", "sim:station", "--vessel", "--thrusters", "T2,T3", "--model",
          tmp_path / "model.json", "--duration", "900", "--fault", "T2.n:drift=0.001@700",
          "--db", db, check=True)
    alarms = [json.loads(line) for line in
              dpfdi("alarms", "--db", db, "--json", check=True).stdout.splitlines()]
    assert [(a["source"], a["sensor"], a["kind"]) for a in alarms] == [("T2", "n", "sensor-fault")]
    listed = dpfdi("events", "--db", db, "--kind", "identification", "--json", check=True)
    assert sorted(json.loads(line)["source"] for line in listed.stdout.splitlines()) == [
        "T2", "T3"]


def test_a_vessel_recording_is_replayed_for_the_configured_thrusters(
    model: IdentifiedModel, tmp_path: Path
) -> None:
    recording, config = tmp_path / "vessel.csv", tmp_path / "vessel.toml"
    dpfdi("simulate", "--vessel", "--duration", "700", "--seed", "3", "--out", recording,
          "--fault", "T3.va:bias=30@500", check=True)
    dpfdi("config", "init", config, check=True)
    config.write_text(config.read_text() + '\n[vessel]\nthrusters = ["T3", "T4"]\n'
                      "\n[tracking]\nadaptation_time = 300.0\n")
    model.save(tmp_path / "model.json")
    db = tmp_path / "replay.db"
    dpfdi("run", "--source", f"csv:{recording}", "--config", config, "--model",
          f"T3={tmp_path / 'model.json'}", "--model", f"T4={tmp_path / 'model.json'}",
          "--db", db, check=True)
    with Store(db) as store:
        verdicts = [(v.source, v.faulty_device) for v in store.verdicts()]
        sources = {e.source for e in store.events()}
    assert verdicts == [("T3", "va")]
    assert sources == {"T3", "T4"}


@pytest.mark.parametrize("arguments, expected", [
    (["--source", "sim:step", "--vessel"], "the vessel keeps station; use sim:station"),
    (["--source", "sim:station", "--vessel", "--fault", "n:bias=1@3"], "name its thruster"),
    (["--source", "sim:station", "--vessel", "--model", "T9=m.json"], "unknown thruster 'T9'"),
    (["--source", "sim:station", "--thrusters", "T1,T1"], "expected distinct names"),
])
def test_bad_vessel_options_are_one_line_and_exit_2(
    tmp_path: Path, arguments: list[str], expected: str
) -> None:
    result = dpfdi("run", *arguments, "--db", tmp_path / "x.db")
    assert result.returncode == 2
    assert expected in result.stderr and len(result.stderr.strip().splitlines()) == 1
