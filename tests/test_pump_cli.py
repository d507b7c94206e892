"""The pump of configs/pump.toml from the command line: simulate, identify, diagnose, run.

The same commands and code as the thruster's, with ``--config``: nothing in the engine
knows it is a pump.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dpfdi.cli import app
from dpfdi.configuration import example_text
from dpfdi.store.sqlite import Store


def dpfdi(*arguments: object) -> str:
    result = CliRunner().invoke(app, [str(a) for a in arguments])
    assert result.exit_code == 0, result.output
    return result.stdout


@pytest.fixture(scope="module")
def pump(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("pump")
    (folder / "pump.toml").write_text(example_text("pump"), encoding="utf-8")
    dpfdi("simulate", "--config", folder / "pump.toml", "--duration", 1200, "--seed", 1,
          "--out", folder / "step.csv")
    dpfdi("identify", folder / "step.csv", "--config", folder / "pump.toml",
          "--out", folder / "model.json")
    dpfdi("simulate", "--config", folder / "pump.toml", "--duration", 500, "--seed", 3,
          "--fault", "t1:bias=5@300", "--out", folder / "run.csv")
    return folder


def test_diagnose_isolates_the_t1_bias(pump: Path) -> None:
    verdict = json.loads(dpfdi("diagnose", pump / "run.csv", "--config", pump / "pump.toml",
                               "--model", pump / "model.json", "--json"))
    assert (verdict["status"], verdict["faulty_group"], verdict["faulty_device"]) == (
        "isolated", "P_hyd1", "t1")
    assert 300.0 <= verdict["detected_at"] < 310.0


def test_run_isolates_the_t1_bias_and_raises_its_alarm(pump: Path) -> None:
    dpfdi("run", "--config", pump / "pump.toml", "--source", f"csv:{pump / 'run.csv'}",
          "--model", pump / "model.json", "--db", pump / "pump.db")
    with Store(pump / "pump.db") as store:
        verdicts = [e for e in store.events(kind="verdict")]
        alarms = store.alarms(standing_only=True)
    assert [(e.sensor, e.data["status"]) for e in verdicts] == [("t1", "isolated")]
    assert [(a.sensor, a.kind, a.source) for a in alarms] == [
        ("t1", "sensor-fault", "centrifugal pump")]


def test_a_model_of_another_plant_is_one_line_and_exit_2(pump: Path) -> None:
    result = CliRunner().invoke(app, [
        "diagnose", str(pump / "run.csv"), "--model", str(pump / "model.json")])
    assert result.exit_code == 2
    assert result.output.count("\n") == 1 and "Traceback" not in result.output
    assert "identified for 'centrifugal pump'" in result.output
    assert "does not fit 'DP thruster'" in result.output
    result = CliRunner().invoke(app, [
        "run", "--source", f"csv:{pump / 'run.csv'}", "--model", str(pump / "model.json"),
        "--db", str(pump / "thruster.db")])
    assert result.exit_code == 2 and result.output.count("\n") == 1, result.output
    assert "does not fit 'DP thruster'" in result.output
