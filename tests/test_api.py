"""The Python API: what ``import dpfdi`` offers, the README's example, one path with the CLI."""

from __future__ import annotations

import doctest
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import dpfdi
from dpfdi.identify import IdentifiedModel

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_python_api_example_runs() -> None:
    result = doctest.testfile(str(README), module_relative=False, verbose=False,
                              optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 10
    assert result.failed == 0


def test_import_dpfdi_loads_neither_numpy_scipy_nor_pandas() -> None:
    code = ("import sys, dpfdi; heavy = [m for m in ('numpy', 'scipy', 'pandas') "
            "if m in sys.modules]; print(','.join(heavy))")
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True).stdout.strip()
    assert output == ""


def test_every_exported_name_resolves() -> None:
    for name in dpfdi.__all__:
        assert getattr(dpfdi, name) is not None, name
    assert set(dpfdi.__all__) <= set(dir(dpfdi))
    with pytest.raises(AttributeError):
        dpfdi.no_such_name  # noqa: B018


def test_dpfdi_identify_stays_the_function_after_the_subpackage_is_imported() -> None:
    import dpfdi.identify.model  # noqa: F401  (the import system sets the parent's attribute)

    assert callable(dpfdi.identify) and dpfdi.identify.__module__ == "dpfdi.api"


def test_update_is_step_then_drain(model: IdentifiedModel) -> None:
    config = dpfdi.load_config()
    recording = dpfdi.simulate(config, duration=80.0, seed=4)
    names = [c for c in recording.columns if c != "time"]
    updated = dpfdi.Supervisor.from_config(config, model)
    stepped = dpfdi.Supervisor.from_config(config, model)
    by_update, by_step = [], []
    for time, *values in recording.itertuples(index=False):
        reading = dict(zip(names, values, strict=True))
        by_update += updated.update(time, reading)
        stepped.step(time, reading)
        by_step += stepped.drain()
    assert [e.to_dict() for e in by_update] == [e.to_dict() for e in by_step]
    assert [e.data.get("state") for e in by_update if e.kind == "state"] == [
        "safe-check", "supervising"]


def test_dpfdi_run_and_the_api_give_the_same_events(
    model: IdentifiedModel, tmp_path: Path
) -> None:
    """``dpfdi run`` builds its supervisor through ``Supervisor.from_config``."""
    import json

    from typer.testing import CliRunner

    from dpfdi.cli import app
    from dpfdi.sources import read_recording, write_recording

    config = dpfdi.load_config()
    recording = dpfdi.simulate(config, duration=100.0, seed=5, faults=["n:bias=0.05@70"])
    write_recording(recording, tmp_path / "run.csv")
    model.save(tmp_path / "model.json")
    result = CliRunner().invoke(app, [
        "run", "--source", f"csv:{tmp_path / 'run.csv'}", "--model", str(tmp_path / "model.json"),
        "--db", str(tmp_path / "run.db"), "--json-events"])
    assert result.exit_code == 0, result.output
    from_cli = [json.loads(line) for line in result.stdout.splitlines()]
    supervisor = dpfdi.Supervisor.from_config(config, dpfdi.IdentifiedModel.load(
        tmp_path / "model.json"))
    recording = read_recording(tmp_path / "run.csv")  # the digits the command reads
    names = [c for c in recording.columns if c != "time"]
    from_api = [
        event.to_dict()
        for time, *values in recording.itertuples(index=False)
        for event in supervisor.update(time, dict(zip(names, values, strict=True)))
    ]
    assert any(e["kind"] == "verdict" for e in from_api)
    assert json.loads(json.dumps(from_api)) == from_cli


def test_the_recording_must_have_the_configuration_columns() -> None:
    config = dpfdi.load_config()
    table = dpfdi.simulate(config, duration=20.0).drop(columns=["n_r"])
    with pytest.raises(dpfdi.InputDataError, match="<table>: missing column 'n_r'"):
        dpfdi.identify(table, config)


def test_a_configuration_without_a_simulator_cannot_be_simulated() -> None:
    text = dpfdi.load_config().model_dump(by_alias=True)
    text["system"].pop("simulator")
    for instrument in text["instruments"]:
        instrument.pop("signal")
    config = dpfdi.PlantConfig.model_validate(text)
    with pytest.raises(dpfdi.ConfigError, match="declares no simulator"):
        dpfdi.simulate(config, duration=1.0)


def test_simulate_reads_through_the_configured_instruments() -> None:
    from dpfdi.plant import StepTest
    from dpfdi.plant import simulate as simulate_thruster
    from dpfdi.sensors import measure

    direct = measure(simulate_thruster(StepTest(), 30.0), seed=3)
    through = dpfdi.simulate(dpfdi.load_config(), duration=30.0, seed=3)
    pd.testing.assert_frame_equal(direct, through)


def test_dpfdi_run_tracks_with_the_variation_of_the_station_keeping_tests(
    model: IdentifiedModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The command ships the tuned variation the acceptance tests use, from thruster.toml."""
    import test_station_keeping
    from typer.testing import CliRunner

    from dpfdi.cli import app
    from dpfdi.supervisor.fleet import Fleet

    built: list[Fleet] = []
    original = Fleet.from_config.__func__  # type: ignore[attr-defined]

    def recording(cls: type[Fleet], *args: object, **kwargs: object) -> Fleet:
        fleet = original(cls, *args, **kwargs)
        built.append(fleet)
        return fleet

    monkeypatch.setattr(Fleet, "from_config", classmethod(recording))
    model.save(tmp_path / "model.json")
    result = CliRunner().invoke(app, [
        "run", "--source", "sim:station", "--vessel", "--duration", "2", "--model",
        str(tmp_path / "model.json"), "--db", str(tmp_path / "vessel.db")])
    assert result.exit_code == 0, result.output
    [fleet] = built
    tested = test_station_keeping.CONFIG.system()
    assert dict(tested.variation)["reactive.friction_term"] == (2.0, 0.5)
    for supervisor in fleet.supervisors.values():
        assert supervisor.options.tracking is not None
        assert dict(supervisor.system.variation) == dict(tested.variation)
        assert dict(supervisor.system.priors) == dict(tested.priors)


def test_poor_excitation_is_reported_per_parameter_in_the_plants_own_words() -> None:
    from dpfdi.configuration import example_config

    pump = example_config("pump")
    steady = dpfdi.simulate(pump, duration=200.0, seed=1)
    for column in ("t1", "t2"):  # a fluid at one temperature: b cannot be told from a
        steady[column] = steady[column].iloc[0] + 0.3 * np.sign(np.sin(steady["time"] * 7.0))
    with pytest.raises(dpfdi.InputDataError) as caught:
        dpfdi.identify(steady, pump)
    message = str(caught.value)
    assert "hydraulic." in message and "undetermined" in message
    assert "let the fluid temperature change" in message and "astern" not in message


def test_the_identification_window_and_smoother_come_from_the_configuration() -> None:
    data = dpfdi.load_config().model_dump(by_alias=True)
    data["identification"] = {"duration": 120.0, "smoother_width": 0.5}
    config = dpfdi.PlantConfig.model_validate(data)
    assert dpfdi.Supervisor.from_config(config).options.identification_time == 120.0
    model = dpfdi.identify(dpfdi.simulate(config, duration=300.0, seed=1), config)
    assert model.smoother_width == 0.5
