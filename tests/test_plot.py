"""Figures of a verdict and of a store: what they show, and that they are PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from dpfdi.cli import app
from dpfdi.configuration import THRUSTER, default_config
from dpfdi.diagnosis import diagnose
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response
from dpfdi.plotting import diagnosis_figure_data, store_figure_data
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources import write_recording
from dpfdi.store.sqlite import Store

runner = CliRunner()
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def biased(supervision_run: Response) -> pd.DataFrame:
    table = measure(supervision_run, [parse_fault("ia_r:bias=200@100")], seed=5)
    return table.iloc[:1600].reset_index(drop=True)


def test_the_verdicts_figure_holds_the_evidence_of_the_verdict(
    biased: pd.DataFrame, model: IdentifiedModel
) -> None:
    verdict = diagnose(biased, model, THRUSTER)
    data = diagnosis_figure_data(biased, model, THRUSTER, verdict)
    assert verdict.status == "isolated" and verdict.faulty_device == "ia_r"
    assert verdict.fault is not None and verdict.detected_at is not None
    assert data.markers == {"fault onset": verdict.fault.since,
                            "detected": verdict.detected_at, "isolated": verdict.isolated_at}
    assert set(data.sensors["armature current"]) == {"ia", "ia_r"}
    names = list(verdict.groups)
    end = int(np.searchsorted(data.time, verdict.isolated_at))
    for label, strip in data.strips.items():
        i, j = (names.index(n) for n in label.split("|"))
        assert strip[end] == verdict.matrix[i][j], label
        assert strip[0] == 1.0
    twins = data.ratios["twins ia|ia_r"]
    assert twins[: int(np.searchsorted(data.time, 99.0))].max() < 1.0
    assert twins[end] >= 1.0
    assert "twins ia_r|ia" not in data.ratios


def test_diagnose_draws_the_verdict(
    biased: pd.DataFrame, model: IdentifiedModel, tmp_path: Path
) -> None:
    csv, saved, png = tmp_path / "run.csv", tmp_path / "model.json", tmp_path / "verdict.png"
    write_recording(biased, csv)
    model.save(saved)
    result = runner.invoke(app, ["diagnose", str(csv), "--model", str(saved), "--plot", str(png)])
    assert result.exit_code == 0, result.output
    assert f"figure written to {png}" in result.stdout
    assert png.read_bytes().startswith(PNG) and png.stat().st_size > 20_000
    missing = runner.invoke(app, ["diagnose", str(csv), "--model", str(saved),
                                  "--plot", str(tmp_path / "nowhere" / "x.png")])
    assert missing.exit_code == 2 and "does not exist" in missing.stderr


def test_plot_draws_a_thruster_of_a_store(
    biased: pd.DataFrame, model: IdentifiedModel, tmp_path: Path
) -> None:
    csv, saved, db = tmp_path / "run.csv", tmp_path / "model.json", tmp_path / "vessel.db"
    write_recording(biased, csv)
    model.save(saved)
    assert runner.invoke(app, ["run", "--source", f"csv:{csv}", "--model", str(saved),
                               "--db", str(db)]).exit_code == 0
    with Store(db) as store:
        data = store_figure_data(store, default_config().system(), None)
        verdict = store.verdicts()[0]
    assert data.markers["isolated"] == verdict.time
    assert 99.0 < data.markers["fault onset"] < 101.0
    assert data.markers["fault onset"] <= data.markers["detected"] < data.markers["isolated"]
    assert set(data.sensors["shaft speed"]) == {"n", "n_r"}
    assert any(strip[-1] == 0.0 for strip in data.strips.values())
    png = tmp_path / "store.png"
    result = runner.invoke(app, ["plot", "--db", str(db), "--out", str(png)])
    assert result.exit_code == 0, result.output
    assert png.read_bytes().startswith(PNG)
    wrong = runner.invoke(app, ["plot", "--db", str(db), "--out", str(png), "--thruster", "T9"])
    assert wrong.exit_code == 2 and "--thruster 'T9': the store holds" in wrong.stderr
