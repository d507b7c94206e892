"""Station keeping: one supervisor for the vessel's four thrusters, with on-line identification.

The models come from one step test at the quay (no inflow); in station keeping the
current through the propellers changes their load, the supervisor adapts the models
to it, keeps tracking them, and tells a plant change (fouling) from a sensor fault.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import pytest
from test_diagnose import GROUP_OF, SENSORS, TYPES, spec
from test_recursive import fouling_run

from dpfdi.api import load_config
from dpfdi.detect import DetectionSettings
from dpfdi.diagnosis import diagnose
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response, StationKeeping
from dpfdi.plant.vessel import Fouling, simulate_vessel
from dpfdi.sensors import measure, measure_vessel, parse_fault
from dpfdi.supervisor.events import Event
from dpfdi.supervisor.fleet import Fleet
from dpfdi.supervisor.options import TrackingOptions
from dpfdi.supervisor.scheduler import Supervisor
from dpfdi.supervisor.tracking import Tracker

#: The thruster as `dpfdi run` ships it: every supervisor here is built as the command builds it.
CONFIG = load_config()
ADAPTED = 600.0  # seconds of fault-free station keeping the models are adapted on
FAULT_AT = 700.0


def supervise(
    table: pd.DataFrame, model: IdentifiedModel, names: Sequence[str]
) -> tuple[Fleet, list[Event]]:
    """Run one fleet of supervisors with on-line identification over the recording."""
    fleet = Fleet.from_config(CONFIG, {"": model}, names)
    columns = [c for c in table.columns if c.partition(".")[0] in names]
    values, times = table[columns].to_numpy(), table["time"].to_numpy()
    events: list[Event] = []
    for k in range(len(times)):
        fleet.step(float(times[k]), dict(zip(columns, values[k].tolist(), strict=True)))
        events.extend(fleet.drain())
    return fleet, events


def thruster_table(table: pd.DataFrame, name: str) -> pd.DataFrame:
    columns = [c for c in table.columns if c.startswith(f"{name}.")]
    part = table[["time", *columns]]
    return part.rename(columns={c: c.partition(".")[2] for c in columns})


def test_a_fault_free_hour_in_rough_weather_raises_no_alarm(model: IdentifiedModel) -> None:
    vessel = simulate_vessel(3600.0, "rough", seed=3)
    # The inflow is real: the bollard model with every pair of groups tested does not
    # describe station keeping; the shipped configuration, which lets the load move, does.
    first = thruster_table(measure_vessel(vessel, seed=5), "T1").iloc[:3000]
    quay = DetectionSettings(unmeasured_load=False)
    assert diagnose(first, model, CONFIG.system(), settings=quay).status != "healthy"
    assert diagnose(first, model, CONFIG.system(), settings=CONFIG.detection()).status == (
        "healthy")
    fleet, events = supervise(measure_vessel(vessel, seed=5), model, vessel.parameters.layout.names)
    # No alarm of any kind: no sensor fault, and no process change either (the tracker
    # learns block means long against the waves' periods, see TrackingOptions.block).
    assert [a.message for a in fleet.alarms.alarms()] == []
    assert [e.message for e in events if e.kind in ("verdict", "process-change")] == []
    adapted = [e.source for e in events if e.kind == "identification" and e.time < ADAPTED + 60]
    assert sorted(adapted) == list(vessel.parameters.layout.names)
    # Supervision never stops again after the first adaptation: no model mismatch.
    assert [e for e in events if e.data.get("reason") == "model mismatch"] == []
    assert {s.phase.value for s in fleet.supervisors.values()} == {"supervising"}


def test_a_fault_free_hour_in_moderate_weather_raises_no_alarm_at_all(
    model: IdentifiedModel,
) -> None:
    """Moderate weather: no alarm of any kind, not even a process change. A tunnel and
    an azimuth thruster are watched (the rough hour watches all four)."""
    vessel = simulate_vessel(3600.0, "moderate", seed=3)
    fleet, events = supervise(measure_vessel(vessel, seed=5), model, ["T2", "T3"])
    assert [a.message for a in fleet.alarms.alarms()] == []
    assert [e.message for e in events if e.kind in ("verdict", "process-change")] == []


def test_a_sudden_change_of_the_load_raises_no_sensor_alarm_and_stops_no_test(
    model: IdentifiedModel,
) -> None:
    # K_Q +6 % within 10 s at t = 900 s (a rope in the propeller): every twin still agrees.
    run = fouling_run(StationKeeping(seed=5), 1500.0, 900.0, 910.0, 0.06)
    table = measure(run, seed=8)
    watcher = Supervisor.from_config(CONFIG, model,
                                     tracking=TrackingOptions(adaptation_time=300.0))
    columns = list(table.columns[1:])
    for values in table[["time", *columns]].to_numpy().tolist():
        watcher.step(values[0], dict(zip(columns, values[1:], strict=True)))
    events = watcher.drain()
    assert [e for e in events if e.data.get("reason") == "model mismatch"] == []
    assert [e for e in events if e.kind == "verdict"] == []
    assert [a for a in watcher.alarms.alarms() if a.kind != "process-change"] == []
    assert watcher.phase.value == "supervising"


def test_propeller_fouling_is_a_process_parameter_change_not_a_sensor_fault(
    model: IdentifiedModel,
) -> None:
    fouling = Fouling("T1", torque_increase=0.10, start=ADAPTED, duration=2400.0)
    vessel = simulate_vessel(3600.0, "moderate", seed=2, fouling=fouling)
    fleet, events = supervise(measure_vessel(vessel, seed=5), model, ["T1"])
    changes = [e for e in events if e.kind == "process-change"]
    assert [e.source for e in changes] == ["T1"]
    change = changes[0].data["change"]
    assert change["function"] == "reactive"
    assert ADAPTED < changes[0].time < 3600.0
    load = next(p for p in change["parameters"] if p["name"] == "reactive.load_ahead")
    assert load["relative_change"] > 0.0 and load["z"] > 0.0
    alarms = fleet.alarms.alarms()
    assert [(a.source, a.kind, a.priority.value) for a in alarms] == [
        ("T1", "process-change", "low")
    ]
    assert not [e for e in events if e.kind == "verdict"]
    # The operator accepts the fouled propeller as the new reference: the alarm clears.
    t1 = fleet.supervisors["T1"]
    fleet.acknowledge(alarms[0].id, operator="chief", time=3600.0)
    assert fleet.alarms.get(alarms[0].id).state.value == "normal"
    assert t1.tracker is not None
    np.testing.assert_allclose(t1.tracker.detector.reference.theta, t1.model.theta)


@pytest.fixture(scope="module")
def station() -> Response:
    return simulate_vessel(1200.0, "moderate", seed=4)


@pytest.fixture(scope="module")
def adapted(station: Response, model: IdentifiedModel) -> Mapping[str, IdentifiedModel]:
    """Each thruster's step-test model adapted on its first fault-free minutes."""
    table = measure_vessel(station, seed=6)
    models = {}
    for name in ("T1", "T3"):
        tracker = Tracker(CONFIG.system(), model, TrackingOptions(adaptation_time=ADAPTED - 10.0))
        part = thruster_table(table[table["time"] < ADAPTED], name)
        for row in part.to_dict("records"):
            tracker.push(float(row["time"]), row, suspected=False)
        assert not tracker.adapting
        models[name] = tracker.model
    return models


@pytest.mark.parametrize("kind", TYPES)
@pytest.mark.parametrize("sensor", SENSORS)
@pytest.mark.parametrize("thruster", ["T1", "T3"])  # a bow tunnel thruster, a stern azimuth
def test_each_fault_type_on_each_sensor_of_two_thrusters_is_isolated_in_station_keeping(
    station: Response, adapted: Mapping[str, IdentifiedModel], thruster: str, sensor: str,
    kind: str,
) -> None:
    faults = {thruster: [parse_fault(spec(sensor, kind, FAULT_AT))]}
    table = measure_vessel(station, faults, seed=6)
    recording = thruster_table(table[table["time"] >= ADAPTED], thruster).reset_index(drop=True)
    verdict = diagnose(recording, adapted[thruster], CONFIG.system())
    assert (verdict.status, verdict.faulty_device) == ("isolated", sensor), verdict.explanation
    assert verdict.faulty_group == GROUP_OF[sensor]
    assert verdict.detected_at is not None and FAULT_AT - 1.1 <= verdict.detected_at
    assert verdict.fault is not None and verdict.fault.kind == kind


def test_faults_on_two_thrusters_are_each_named_with_their_thruster(
    model: IdentifiedModel, station: Response
) -> None:
    faults = {"T2": [parse_fault("n:drift=0.001@700")], "T4": [parse_fault("va_r:bias=30@800")]}
    # T1 watched alongside as the healthy one (the fault-free hour covers all four).
    fleet, events = supervise(measure_vessel(station, faults, seed=6), model,
                              ["T1", "T2", "T4"])
    verdicts = [(e.source, e.sensor, e.data["status"]) for e in events if e.kind == "verdict"]
    assert verdicts == [("T2", "n", "isolated"), ("T4", "va_r", "isolated")]
    alarms = [(a.source, a.sensor, a.kind) for a in fleet.alarms.alarms()]
    assert alarms == [("T2", "n", "sensor-fault"), ("T4", "va_r", "sensor-fault")]
    assert fleet.supervisors["T1"].phase.value == "supervising"
