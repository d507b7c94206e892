"""A real plant's recording as it comes: ';'-separated, ISO 8601 stamps, irregular steps."""

from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import dpfdi
from dpfdi.configuration import example_config, example_text

START = datetime(2024, 5, 1, 12, 0, 0)


def _logger_file(table: pd.DataFrame, path: Path, keep: np.ndarray) -> None:
    """The table as a logger writes it: ';', a timestamp column, some samples missing."""
    kept = table[keep]
    stamps = [(START + timedelta(seconds=float(t))).isoformat() for t in kept["time"]]
    out = kept.drop(columns=["time"])
    out.insert(0, "timestamp", stamps)
    out.to_csv(path, sep=";", index=False, float_format="%.10g")


def _pump(**recording: object) -> dpfdi.PlantConfig:
    """The pump of configs/pump.toml, its recordings as the logger writes them."""
    data = example_config("pump").model_dump(by_alias=True)
    data["recording"] = {"separator": ";", "time": "timestamp", "time_format": "iso",
                         **recording}
    return dpfdi.PlantConfig.model_validate(data)


@pytest.fixture(scope="module")
def step() -> pd.DataFrame:
    return dpfdi.simulate(example_config("pump"), duration=1200.0, seed=1)


def test_an_irregular_iso_recording_is_resampled_and_identified(
    step: pd.DataFrame, tmp_path: Path
) -> None:
    keep = np.random.default_rng(4).random(len(step)) > 0.06  # 6 % of the steps twice as long
    keep[[0, -1]] = True
    _logger_file(step, tmp_path / "bed.csv", keep)
    model = dpfdi.identify(tmp_path / "bed.csv", _pump(resample=True, largest_gap=0.5))
    reference = dpfdi.identify(step, _pump())
    for name, value in reference.parameters.items():
        assert model.parameters[name] == pytest.approx(value, rel=0.05), name
    assert model.sample_rate == pytest.approx(10.0)


def test_irregular_steps_without_resampling_and_a_gap_too_long_are_one_clear_error(
    step: pd.DataFrame, tmp_path: Path
) -> None:
    keep = np.ones(len(step), dtype=bool)
    keep[500] = False  # one step of 0.2 s
    _logger_file(step.iloc[:2000], tmp_path / "bed.csv", keep[:2000])
    with pytest.raises(dpfdi.InputDataError, match=r"row 502, column 'timestamp': time step 0.2 s"):
        dpfdi.identify(tmp_path / "bed.csv", _pump())
    keep[600:615] = False  # 1.6 s without a sample
    _logger_file(step.iloc[:2000], tmp_path / "gap.csv", keep[:2000])
    with pytest.raises(dpfdi.InputDataError, match=r"gap of 1.6 s after 59.9 s"):
        dpfdi.identify(tmp_path / "gap.csv", _pump(resample=True, largest_gap=1.0))


def test_a_stamp_that_is_not_iso_names_its_row(tmp_path: Path) -> None:
    (tmp_path / "bad.csv").write_text(
        "timestamp;i;u;q;p;t1;t2\n2024-05-01T12:00:00;1;1;1;1;1;1\nyesterday;1;1;1;1;1;1\n",
        encoding="utf-8")
    with pytest.raises(dpfdi.InputDataError, match=r"row 3, column 'timestamp': 'yesterday'"):
        dpfdi.identify(tmp_path / "bad.csv", _pump())


def test_dpfdi_run_reads_the_configured_format(step: pd.DataFrame, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from dpfdi.cli import app
    from dpfdi.store.sqlite import Store

    config = tmp_path / "bed.toml"
    config.write_text(example_text("pump") + '\n[recording]\nseparator = ";"\n'
                      'time = "timestamp"\ntime_format = "iso"\nresample = true\n',
                      encoding="utf-8")
    dpfdi.identify(step, dpfdi.load_config(config)).save(tmp_path / "model.json")
    run = dpfdi.simulate(example_config("pump"), duration=150.0, seed=6)
    keep = np.random.default_rng(5).random(len(run)) > 0.06
    keep[0] = True
    _logger_file(run, tmp_path / "bed.csv", keep)
    result = CliRunner().invoke(app, [
        "run", "--config", str(config), "--source", f"csv:{tmp_path / 'bed.csv'}",
        "--model", str(tmp_path / "model.json"), "--db", str(tmp_path / "bed.db")])
    assert result.exit_code == 0, result.output
    assert f"{int(keep.sum())} samples" in result.output and "0 data warnings" in result.output
    with Store(tmp_path / "bed.db") as store:
        states = [e.data.get("state") for e in store.events(kind="state")]
    assert "supervising" in states
