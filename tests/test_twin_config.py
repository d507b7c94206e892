"""Twins configured as a plant engineer writes them: declared noise, known offset.

Through the configuration path only: TOML text → :func:`dpfdi.load_config` →
:func:`dpfdi.simulate`, :func:`dpfdi.identify`, :func:`dpfdi.diagnose` and ``dpfdi run``.
The pump's thermocouples t1 and t2 are twins with a true noise of 0.3 °C.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

import dpfdi
from dpfdi.cli import app
from dpfdi.configuration import PlantConfig, example_text
from dpfdi.errors import ConfigError
from dpfdi.report import print_model
from dpfdi.store.sqlite import Store

PUMP = example_text("pump")
T2_LAST = 'twin = "t1"'  # t2's last line
OFFSET = 0.8  # °C: t2 sits where the fluid is warmer, or reads high by its calibration


def config(tmp_path: Path, text: str, name: str = "pump.toml") -> PlantConfig:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return dpfdi.load_config(path)


def with_offset(text: str, offset: float = OFFSET) -> str:
    assert text.count(T2_LAST) == 1
    return text.replace(T2_LAST, f"{T2_LAST}\noffset = {offset!r}")


def without_twin_noise(text: str) -> str:
    lines = text.splitlines(keepends=True)
    twins = [k for k, line in enumerate(lines) if line.startswith("twin = ")]
    for k in twins:  # each twin's noise is the line two above its twin line
        assert lines[k - 2] == "noise = 0.3\n"
        lines[k - 2] = ""
    return "".join(lines)


@pytest.fixture(scope="module")
def step_test() -> object:
    return dpfdi.simulate(PlantConfig.from_toml_text(PUMP, "pump.toml"), duration=1200.0,
                          seed=1)


def test_a_declared_noise_on_a_twin_is_used_and_the_estimate_reported_beside_it(
    tmp_path: Path, step_test: object
) -> None:
    declared = config(tmp_path, PUMP.replace("noise = 0.3", "noise = 0.45", 1))
    model = dpfdi.identify(step_test, declared)  # type: ignore[arg-type]
    assert model.noise["t1"] == 0.45 and model.noise["t2"] == 0.3
    assert model.twin_noise["t1"] == pytest.approx(0.3, rel=0.05)
    assert model.twin_noise["t1"] == model.twin_noise["t2"]
    console = Console(file=io.StringIO(), width=200)
    print_model(console, model)
    shown = console.file.getvalue()  # type: ignore[attr-defined]
    assert "t1 0.45 (declared; twin estimate 0.3" in shown
    assert "check the declared value" in shown
    assert "t2 0.3 (declared; twin estimate 0.3" in shown
    again = dpfdi.IdentifiedModel.from_dict(model.to_dict())
    assert again.twin_noise == model.twin_noise


def test_twins_without_a_declared_noise_use_the_twin_estimate(
    tmp_path: Path, step_test: object
) -> None:
    estimated = config(tmp_path, without_twin_noise(PUMP))
    assert all(i.noise is None for i in estimated.instruments if i.twin is not None)
    model = dpfdi.identify(step_test, estimated)  # type: ignore[arg-type]
    assert model.noise["t1"] == model.twin_noise["t1"] == pytest.approx(0.3, rel=0.05)


def test_a_known_offset_is_simulated_and_removed_before_the_twin_comparison(
    tmp_path: Path,
) -> None:
    offset = config(tmp_path, with_offset(PUMP), "offset.toml")
    plain = config(tmp_path, PUMP)
    step = dpfdi.simulate(offset, duration=1200.0, seed=1)
    assert (step["t2"] - step["t1"]).mean() == pytest.approx(OFFSET, abs=0.03)
    model = dpfdi.identify(step, offset)
    assert model.noise["t2"] == 0.3
    later = dpfdi.simulate(offset, duration=500.0, seed=3)
    assert dpfdi.diagnose(later, model, offset).status == "healthy"
    # The same readings where the offset is not declared: t2 reads 0.8 °C high.
    verdict = dpfdi.diagnose(later, model, plain)
    assert verdict.status == "isolated" and verdict.faulty_device == "t2"
    # dpfdi run removes it too, as it reads the recording.
    later.to_csv(tmp_path / "later.csv", index=False)
    model.save(tmp_path / "model.json")
    result = CliRunner().invoke(app, [
        "run", "--config", str(tmp_path / "offset.toml"), "--source",
        f"csv:{tmp_path / 'later.csv'}", "--model", str(tmp_path / "model.json"),
        "--db", str(tmp_path / "offset.db")])
    assert result.exit_code == 0, result.output
    with Store(tmp_path / "offset.db") as store:
        assert store.events(kind="verdict") == []
        assert store.alarms(standing_only=True) == []
    # And so does the Python API's supervisor, fed sample by sample (as over OPC UA).
    for plant, isolated in ((offset, []), (plain, ["t2"])):
        supervisor = dpfdi.Supervisor.from_config(plant, model)
        columns = [c for c in later.columns if c != "time"]
        events = [event for row in later.itertuples(index=False)
                  for event in supervisor.update(row[0], dict(zip(columns, row[1:], strict=True)))]
        assert [e.data["faulty_device"] for e in events if e.kind == "verdict"] == isolated


@pytest.mark.parametrize(("text", "message"), [
    (with_offset(PUMP, 150.0), "instruments[6].offset: 150 °C is not within the width of "
                               "valid_range (110 °C)"),
    (PUMP.replace('unit = "Pa"\n', 'unit = "Pa"\noffset = 500.0\n'),
     "instruments[4].offset: a known offset is a twin's"),
    (PUMP.replace(T2_LAST, f'{T2_LAST}\noffset = "0.8"'),
     "instruments[6].offset: input should be a valid number, got '0.8'"),
])
def test_a_wrong_offset_is_refused_naming_the_field(
    tmp_path: Path, text: str, message: str
) -> None:
    with pytest.raises(ConfigError) as caught:
        config(tmp_path, text)
    assert f"pump.toml: {message}" in str(caught.value)
