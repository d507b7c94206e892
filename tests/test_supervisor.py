"""The scheduler walks every branch of the paper's Fig. 2 flow chart."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.detect import DetectionSettings
from dpfdi.identify import IdentifiedModel, identify
from dpfdi.plant import Response, StepTest, simulate
from dpfdi.sensors import DEFAULT_INSTRUMENTS, Instrument, measure, parse_fault
from dpfdi.supervisor.alarms import AlarmState, Priority
from dpfdi.supervisor.events import Event
from dpfdi.supervisor.scheduler import Phase, Supervisor, SupervisorOptions
from dpfdi.supervisor.validated import validate

OPTIONS = SupervisorOptions(confirmation_time=30.0)


def feed(supervisor: Supervisor, table: pd.DataFrame, until: float | None = None) -> list[Event]:
    for record in table.to_dict("records"):
        if until is not None and record["time"] > until:
            break
        supervisor.step(float(record["time"]), record)
    return supervisor.drain()


def states(events: Iterable[Event]) -> list[str]:
    return [e.data["state"] for e in events if e.kind == "state"]


def test_safe_start_then_supervision_without_fault(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, measure(supervision_run, seed=4))
    assert states(events) == ["safe-check", "supervising"]
    assert supervisor.phase is Phase.SUPERVISING
    assert not supervisor.alarms.alarms()
    assert all(s.quality == "good" for s in supervisor.latest)


def test_fault_is_isolated_alarmed_acknowledged_and_supervision_resumes(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    table = measure(supervision_run, [parse_fault("ia_r:bias=200@100-150")], seed=5)
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, table, until=160.0)
    assert states(events) == ["safe-check", "supervising", "fault-detected", "awaiting-repair"]
    verdict = next(e for e in events if e.kind == "verdict")
    assert verdict.data["faulty_device"] == "ia_r" and verdict.data["fault_type"] == "bias"
    alarm = supervisor.alarms.alarms()[0]
    assert (alarm.sensor, alarm.priority, alarm.state) == (
        "ia_r", Priority.HIGH, AlarmState.UNACKNOWLEDGED)
    # The crew repairs the sensor (the fault ended at 150 s) and acknowledges.
    supervisor.acknowledge(alarm.id, operator="Chief Engineer", time=160.0)
    assert states(supervisor.drain()) == ["safe-check"]
    assert supervisor.phase is Phase.SAFE_CHECK
    acknowledged = supervisor.alarms.get(alarm.id)
    assert acknowledged.state is AlarmState.ACKNOWLEDGED
    assert acknowledged.acknowledged_by == "Chief Engineer"
    events = feed(supervisor, table[table["time"] > 160.0])
    assert states(events) == ["supervising"]
    assert supervisor.alarms.get(alarm.id).state is AlarmState.NORMAL


def test_a_fault_present_at_start_is_caught_by_the_safe_condition_check(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    """Caught by the safe check; under an unmeasured load no fault-free data tells which
    twin, so both are named; with every pair tested (at the quay) the device is isolated."""
    table = measure(supervision_run, [parse_fault("n:bias=0.05@5")], seed=6)
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, table)
    assert states(events)[:3] == ["safe-check", "fault-detected", "awaiting-repair"]
    verdict = next(e for e in events if e.kind == "verdict")
    assert verdict.data["status"] == "ambiguous" and set(verdict.data["candidates"]) == {
        "n", "n_r"}
    quay = Supervisor(THRUSTER, model, DetectionSettings(unmeasured_load=False), OPTIONS)
    events = feed(quay, table, until=60.0)
    assert states(events)[:2] == ["safe-check", "fault-detected"]
    assert quay.fault_device == "n"


def test_without_a_model_the_stream_step_test_is_identified_first() -> None:
    stream = measure(simulate(StepTest(), 800.0), [parse_fault("va:bias=30@700")], seed=7)
    options = replace(OPTIONS, identification_time=590.0)
    supervisor = Supervisor(THRUSTER, None, options=options)
    events = feed(supervisor, stream)
    assert any(e.kind == "identification" and "identified" in e.message for e in events)
    assert states(events)[:3] == ["identifying", "safe-check", "supervising"]
    assert supervisor.fault_device == "va"


def test_an_unexcited_stream_says_it_waits_for_a_step_test() -> None:
    flat = measure(simulate(StepTest(levels=(0.5,), dwell=1e9), 120.0), seed=1)
    supervisor = Supervisor(THRUSTER, None, options=replace(OPTIONS, identification_time=100.0))
    events = feed(supervisor, flat)
    failed = [e for e in events if e.kind == "identification"]
    assert failed and "waiting for a step test" in failed[0].message
    assert supervisor.phase is Phase.IDENTIFYING


def test_double_redundancy_reconfigures_instead_of_stopping(supervision_run: Response) -> None:
    spare = Instrument("ia_s", "current", "A", noise=10.0)
    instruments = (*DEFAULT_INSTRUMENTS, spare)
    system = replace(
        THRUSTER,
        variables={**THRUSTER.variables, "armature_current": ("ia", "ia_r", "ia_s")},
        twins={**THRUSTER.twins, "ia_s": "ia"},
    )
    model = identify(measure(simulate(StepTest(), 600.0), instruments=instruments, seed=2), system)
    table = measure(supervision_run, [parse_fault("ia_r:gain=1.06@100")],
                    instruments=instruments, seed=3)
    supervisor = Supervisor(system, model, options=OPTIONS)
    events = feed(supervisor, table)
    assert states(events) == ["safe-check", "supervising", "fault-detected", "supervising"]
    reconfiguration = next(e for e in events if e.kind == "reconfiguration")
    assert reconfiguration.data["spare"] == "ia_s"
    alarm = supervisor.alarms.alarms()[0]
    assert (alarm.kind, alarm.priority, alarm.sensor) == ("reconfigured", Priority.LOW, "ia_r")
    assert supervisor.system.groups[2].sensors["current"] == "ia_s"
    assert supervisor.phase is Phase.SUPERVISING  # and stays so on the healthy sensors
    current = next(s for s in supervisor.latest if s.variable == "armature_current")
    assert "ia_r" not in current.origin


def test_two_faults_give_an_ambiguous_alarm(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    faults = [parse_fault("ia:bias=150@100"), parse_fault("n_r:bias=0.05@100")]
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, measure(supervision_run, faults, seed=3))
    verdict = next(e for e in events if e.kind == "verdict")
    assert verdict.data["status"] == "ambiguous"
    assert supervisor.phase is Phase.AWAITING_REPAIR
    assert supervisor.alarms.alarms()[0].sensor is None


def test_communication_loss_is_its_own_alarm_and_restarts_the_checks(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    table = measure(supervision_run, seed=9)
    gap = table[(table["time"] < 80.0) | (table["time"] > 90.0)]
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, gap)
    lost = [e for e in events if e.kind == "alarm" and "no sample" in e.message]
    assert lost and lost[0].time == pytest.approx(79.9 + 2.0)
    alarm = supervisor.alarms.alarms()[0]
    assert alarm.kind == "communication-loss"
    assert alarm.state is AlarmState.RETURNED_UNACKNOWLEDGED
    assert not any(e.kind == "verdict" for e in events)
    assert states(events) == ["safe-check", "supervising", "safe-check", "supervising"]


def test_out_of_order_and_duplicate_samples_are_rejected_and_counted(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    table = measure(supervision_run, seed=10).iloc[:1200]
    shuffled = pd.concat([table.iloc[:500], table.iloc[[400, 499]], table.iloc[500:]])
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, shuffled)
    warnings = [e for e in events if e.kind == "warning"]
    assert len(warnings) == 2 and supervisor.rejected == 2
    assert "2 rejected so far" in warnings[-1].message
    assert not any(e.kind == "verdict" for e in events)


def test_missing_readings_are_no_reading_not_a_fault(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    table = measure(supervision_run, seed=11)
    table.loc[(table["time"] > 100) & (table["time"] < 105), "ia"] = np.nan
    table.loc[table.index % 97 == 0, "n_r"] = np.nan
    supervisor = Supervisor(THRUSTER, model, options=OPTIONS)
    events = feed(supervisor, table)
    assert not any(e.kind == "verdict" for e in events)
    assert supervisor.phase is Phase.SUPERVISING


def test_a_reading_outside_its_valid_range_is_a_range_fault_of_that_sensor(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    table = measure(supervision_run, seed=12)
    table.loc[table["time"] >= 120.0, "va_r"] = 9999.0
    options = replace(OPTIONS, ranges={"va": (-1400.0, 1400.0), "va_r": (-1400.0, 1400.0)})
    supervisor = Supervisor(THRUSTER, model, options=options)
    events = feed(supervisor, table, until=130.0)
    verdict = next(e for e in events if e.kind == "verdict")
    assert verdict.data["faulty_device"] == "va_r" and verdict.data["fault_type"] == "range"
    alarm = supervisor.alarms.alarms()[0]
    assert (alarm.kind, alarm.priority) == ("range", Priority.MEDIUM)


def test_checkpoint_and_restore_continue_exactly(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    table = measure(supervision_run, [parse_fault("n_r:drift=0.001@100")], seed=13)
    whole = Supervisor(THRUSTER, model, options=OPTIONS)
    expected = feed(whole, table)
    first = Supervisor(THRUSTER, model, options=OPTIONS)
    before = feed(first, table, until=105.0)
    state = first.get_state()
    second = Supervisor(THRUSTER, model, options=OPTIONS)
    second.set_state(state)
    after = feed(second, table[table["time"] > 105.0])
    assert [(e.time, e.message) for e in before + after] == [
        (e.time, e.message) for e in expected]
    assert [e.key for e in before + after] == [e.key for e in expected]


def test_validated_signal_falls_back_to_the_virtual_sensor(model: IdentifiedModel) -> None:
    # A consistent operating point: V_a = 2·pi·gear·K·n + R_a·I_a = 472.5·1.6 + 0.005·2000.
    reading = {"ia": 2000.0, "ia_r": 2001.0, "va": 766.0, "va_r": 766.5, "n": 1.6, "n_r": 1.6}
    truth = validate(0.0, THRUSTER.variables, reading, (), False, model.virtual)
    lost = validate(0.0, THRUSTER.variables, reading, ("n", "n_r"), False, model.virtual)
    speed = next(s for s in lost if s.variable == "shaft_speed")
    assert (speed.origin, speed.quality) == ("model", "uncertain")
    true_speed = next(s for s in truth if s.variable == "shaft_speed").value
    assert speed.value == pytest.approx(true_speed, abs=0.05)
    nothing = validate(0.0, {"x": ("a", "b")}, {"a": np.nan, "b": np.nan}, (), False, {})
    assert nothing[0].quality == "bad"
