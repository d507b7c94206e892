"""The diagnosis holds while the propeller's load moves with an inflow nobody measures."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_recursive import fouling_run
from typer.testing import CliRunner

import dpfdi
from dpfdi.cli import app
from dpfdi.configuration import PlantConfig
from dpfdi.detect import DetectionSettings
from dpfdi.diagnosis import diagnose as diagnose_table
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response, StationKeeping, simulate
from dpfdi.plant.inflow import Inflow
from dpfdi.rules.attribution import AttributionSettings, attribute
from dpfdi.sensors import measure, parse_fault
from dpfdi.supervisor.options import TrackingOptions

#: The fault sizes of the acceptance: 6 % of the reading (bias, gain), 6 % per minute
#: (drift), 12 noise standard deviations (precision), stuck.
ONSET = 300.0


@pytest.fixture(scope="module")
def config() -> PlantConfig:
    return dpfdi.load_config()


@pytest.fixture(scope="module")
def at_sea() -> Response:
    """Ten minutes of station keeping with the inflow at its largest setting."""
    return simulate(StationKeeping(seed=3), 600.0, inflow=Inflow.level("rough", seed=3))


def fault_spec(run: Response, model: IdentifiedModel, sensor: str, kind: str) -> str:
    reading = float(np.mean(np.abs(measure(run, seed=0)[sensor])))
    size = {
        "bias": 0.06 * reading, "drift": 0.06 * reading / 60.0,
        "precision": 12.0 * model.noise[sensor], "gain": 1.06,
    }
    value = "" if kind == "stuck" else f"={size[kind]:.6g}"
    return f"{sensor}:{kind}{value}@{ONSET:g}"


def test_the_inflow_is_off_by_default_and_reaches_the_sea_range() -> None:
    time = np.arange(0.0, 3600.0, 0.1)
    assert not Inflow().active and not Inflow().advance_speed(time).any()
    rough = Inflow.level("rough", seed=2).advance_speed(time)
    assert 0.4 < rough.mean() < 0.6
    variation = rough - pd.Series(rough).rolling(6000, center=True, min_periods=1).mean()
    assert 0.2 < np.percentile(np.abs(variation), 99.7) < 0.45
    again = Inflow.level("rough", seed=2).advance_speed(time)
    assert np.array_equal(rough, again)
    # Variation from about 10 s to 2 min: little power at periods under 8 s.
    spectrum = np.abs(np.fft.rfft(rough - rough.mean())) ** 2
    frequency = np.fft.rfftfreq(len(rough), 0.1)
    assert spectrum[frequency > 1 / 8].sum() < 0.01 * spectrum.sum()


def test_the_inflow_moves_the_load_the_quay_model_does_not_know(
    config: PlantConfig, model: IdentifiedModel, at_sea: Response
) -> None:
    """Every pair of groups tested, as at the quay: the functions part without a fault."""
    table = measure(at_sea, seed=3)
    quay = diagnose_table(table, model, system=config.system(),
                          settings=DetectionSettings(unmeasured_load=False))
    assert quay.status != "healthy"
    assert dpfdi.diagnose(table, model, config).status == "healthy"


@pytest.mark.parametrize(
    ("sensor", "kind"),
    [("ia", "bias"), ("va_r", "drift"), ("n", "precision"), ("ia_r", "gain"),
     ("n_r", "stuck"), ("va", "bias"), ("n", "drift"), ("ia", "precision")],
)
def test_each_fault_type_is_isolated_at_sea(
    config: PlantConfig, model: IdentifiedModel, at_sea: Response, sensor: str, kind: str
) -> None:
    table = measure(at_sea, [parse_fault(fault_spec(at_sea, model, sensor, kind))], seed=3)
    verdict = dpfdi.diagnose(table, model, config)
    assert (verdict.status, verdict.faulty_device) == ("isolated", sensor), verdict.explanation
    assert verdict.fault is not None and verdict.fault.kind == kind
    assert verdict.detected_at is not None and ONSET - 1.1 <= verdict.detected_at < ONSET + 60


def test_the_stream_gives_the_batch_verdict_at_sea(
    config: PlantConfig, model: IdentifiedModel, at_sea: Response
) -> None:
    table = measure(at_sea, [parse_fault(fault_spec(at_sea, model, "ia_r", "bias"))], seed=3)
    batch = dpfdi.diagnose(table, model, config)
    supervisor = dpfdi.Supervisor.from_config(config, model, tracking=False)
    events = []
    for record in table.to_dict("records"):
        events += supervisor.update(float(record["time"]), record)
    verdict = next(e for e in events if e.kind == "verdict")
    assert verdict.data["faulty_device"] == batch.faulty_device == "ia_r"
    assert batch.isolated_at is not None and abs(verdict.time - batch.isolated_at) <= 1.05
    assert verdict.data["matrix"] == batch.matrix
    assert not [a for a in supervisor.alarms.alarms() if a.sensor not in (None, "ia_r")]


def test_diagnose_from_the_command_line_at_sea(tmp_path, model: IdentifiedModel) -> None:  # type: ignore[no-untyped-def]
    runner = CliRunner()
    recording, model_file = tmp_path / "sea.csv", tmp_path / "model.json"
    model.save(model_file)
    result = runner.invoke(app, [
        "simulate", "--out", str(recording), "--profile", "station", "--duration", "420",
        "--seed", "5", "--inflow", "rough", "--fault", "n_r:bias=0.04@240",
    ])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["diagnose", str(recording), "--model", str(model_file),
                                 "--json"])
    assert result.exit_code == 0, result.output
    assert '"faulty_device": "n_r"' in result.output and '"status": "isolated"' in result.output


# -- the attribution alone -----------------------------------------------------------------


def load_and_twins(seed: int, size: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    load = np.cumsum(rng.normal(0, 0.2, size)) + 3.0 * np.sin(np.arange(size) / 9.0)
    return load, load + rng.normal(0, 1, size), load + rng.normal(0, 1, size)


@pytest.mark.parametrize("seed", range(4))
def test_the_attribution_follows_the_twin_that_changed(seed: int) -> None:
    _, first, second = load_and_twins(seed)
    stepped = second.copy()
    stepped[300:] += 15.0
    path = attribute(first, stepped, 300)
    decided = [a.verdict for a in path if a.decided]
    assert decided and set(decided) == {"second"}
    # The same data, the twins swapped: the other verdict at the same blocks.
    swapped = attribute(stepped, first, 300)
    assert [a.verdict for a in swapped] == [
        {"first": "second", "second": "first"}.get(a.verdict, a.verdict) for a in path
    ]


def test_a_load_that_jumps_with_the_onset_blames_no_twin() -> None:
    load, first, second = load_and_twins(7)
    first, second = first.copy(), second.copy()
    first[300:] -= 7.5             # the load drops by half the fault at the onset ...
    second[300:] += 15.0 - 7.5     # ... and the second twin gains the fault
    verdicts = {a.verdict for a in attribute(first, second, 300)}
    assert "neither" in verdicts and not verdicts & {"first", "second"}


def test_without_fault_free_history_no_twin_is_blamed() -> None:
    _, first, second = load_and_twins(1)
    second = second.copy()
    second[30:] += 20.0
    path = attribute(first, second, 30)
    assert {a.verdict for a in path} == {"no-history"} and path[0].history < 60


def test_bad_attribution_settings_name_the_field() -> None:
    with pytest.raises(ValueError, match="separation"):
        AttributionSettings(separation=4.0, fit=3.0)
    with pytest.raises(ValueError, match="order"):
        AttributionSettings(order=0)


def test_a_model_mismatch_is_adapted_beside_supervision(
    config: PlantConfig, model: IdentifiedModel
) -> None:
    """With every pair of groups tested (the quay's setting), a sudden load change at 400 s
    is a model mismatch at the horizon; the model is adapted anew while the twins are still
    tested, so a twin-visible fault during that adaptation is detected as soon as outside it."""
    run = fouling_run(StationKeeping(seed=5), 1000.0, 400.0, 410.0, 0.06)
    options = config.supervisor_options(tracking=TrackingOptions(adaptation_time=240.0))
    strict = DetectionSettings(false_alarm_interval=config.detection().false_alarm_interval,
                               unmeasured_load=False)

    def detection(fault: str) -> tuple[float, list[dpfdi.Event]]:
        table = measure(run, [parse_fault(fault)], seed=8)
        supervisor = dpfdi.Supervisor(config.system(), model, strict, options)
        columns = list(table.columns[1:])
        events: list[dpfdi.Event] = []
        for values in table[["time", *columns]].to_numpy().tolist():
            events += supervisor.update(values[0], dict(zip(columns, values[1:], strict=True)))
        twin = next(e for e in events if e.kind == "evidence" and "ia|ia_r" in e.message)
        return twin.time, events

    during, events = detection("ia_r:bias=150@720")
    again = [e for e in events if e.data.get("reason") == "model mismatch"]
    assert len(again) == 1 and 400.0 < again[0].time < 720.0
    assert again[0].time + 240.0 > during  # the fault came while the model was adapted
    before, _ = detection("ia_r:bias=150@330")  # the same fault, no adaptation under way
    assert during - 720.0 == pytest.approx(before - 330.0, abs=0.3)
    assert not [e for e in events if e.kind == "state" and e.data["state"] == "adapting"
                and e.time > 400.0]


def test_run_supervises_a_simulated_thruster_at_sea_from_the_command_line(
    tmp_path, model: IdentifiedModel  # type: ignore[no-untyped-def]
) -> None:
    runner = CliRunner()
    model_file, store = tmp_path / "model.json", tmp_path / "sea.db"
    model.save(model_file)
    result = runner.invoke(app, [
        "run", "--source", "sim:station", "--inflow", "rough", "--duration", "420",
        "--seed", "4", "--fault", "ia_r:bias=150@300", "--model", str(model_file),
        "--db", str(store), "--no-tracking",
    ])
    assert result.exit_code == 0, result.output
    alarms = runner.invoke(app, ["alarms", "--db", str(store), "--json"])
    assert '"sensor": "ia_r"' in alarms.output and '"sensor": "ia"' not in alarms.output
    refused = runner.invoke(app, ["run", "--source", "sim:station", "--vessel", "--inflow",
                                  "rough", "--db", str(tmp_path / "v.db")])
    assert refused.exit_code == 2 and "--inflow" in refused.output
