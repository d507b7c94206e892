"""Diagnosis isolates every single sensor fault of every type and stays quiet without one."""

from __future__ import annotations

import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.detect import DetectionSettings
from dpfdi.diagnosis import diagnose
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response, StationKeeping, StepTest, simulate
from dpfdi.sensors import measure, parse_fault

#: Clearly detectable sizes: bias 4-5 % of range, drift reaching that in ~1 min,
#: precision 6-10 times the noise, gain ±5 %, stuck at the last reading.
SIZES = {
    "ia": {"bias": "150", "drift": "3", "precision": "60", "gain": "1.06"},
    "va": {"bias": "30", "drift": "0.6", "precision": "25", "gain": "1.04"},
    "n": {"bias": "0.05", "drift": "0.001", "precision": "0.05", "gain": "1.04"},
}
#: A second set: smaller, opposite sign, to show sizes are estimated, not recognised.
SMALL_SIZES = {
    "ia": {"bias": "-80", "drift": "-1.5", "precision": "40", "gain": "0.96"},
    "va": {"bias": "-15", "drift": "-0.3", "precision": "15", "gain": "0.97"},
    "n": {"bias": "-0.03", "drift": "-0.0006", "precision": "0.03", "gain": "0.97"},
}
PARAMETER = {"bias": "size", "drift": "rate", "precision": "sigma", "gain": "factor"}
SENSORS = ("ia", "ia_r", "va", "va_r", "n", "n_r")
TYPES = ("bias", "drift", "precision", "gain", "stuck")
GROUP_OF = {"ia": "MVa", "va": "MVa", "n": "MVr", "ia_r": "MVa'", "va_r": "MVa'", "n_r": "MVr'"}


def spec(sensor: str, kind: str, start: float = 100.0, sizes: dict = SIZES) -> str:  # type: ignore[type-arg]
    if kind == "stuck":
        return f"{sensor}:stuck@{start:g}"
    return f"{sensor}:{kind}={sizes[sensor.removesuffix('_r')][kind]}@{start:g}"


@pytest.mark.parametrize("kind", TYPES)
@pytest.mark.parametrize("sensor", SENSORS)
def test_each_fault_type_on_each_sensor_is_isolated_exactly(
    model: IdentifiedModel, supervision_run: Response, sensor: str, kind: str
) -> None:
    table = measure(supervision_run, [parse_fault(spec(sensor, kind))], seed=7)
    verdict = diagnose(table, model, THRUSTER)
    assert verdict.status == "isolated", verdict.explanation
    assert verdict.faulty_device == sensor
    assert verdict.faulty_group == GROUP_OF[sensor]
    # The filters are centred (±1.05 s), so a batch diagnosis may see the onset that early.
    assert verdict.detected_at is not None and 98.9 <= verdict.detected_at < 130.0
    check_identified(verdict, table, sensor, kind, SIZES)


@pytest.mark.parametrize("kind", TYPES[:4])
@pytest.mark.parametrize("sensor", SENSORS)
def test_smaller_faults_of_the_other_sign_are_identified_with_their_size(
    model: IdentifiedModel, supervision_run: Response, sensor: str, kind: str
) -> None:
    table = measure(supervision_run, [parse_fault(spec(sensor, kind, 150.0, SMALL_SIZES))], seed=9)
    verdict = diagnose(table, model, THRUSTER)
    assert (verdict.status, verdict.faulty_device) == ("isolated", sensor), verdict.explanation
    check_identified(verdict, table, sensor, kind, SMALL_SIZES)


def check_identified(verdict, table, sensor, kind, sizes) -> None:  # type: ignore[no-untyped-def]
    """The identified type is right and the true size lies in the reported interval."""
    assert verdict.fault is not None
    assert verdict.fault.kind == kind, verdict.fault
    if kind == "stuck":
        value = verdict.fault.parameters["value"][0]
        frozen = table[sensor].to_numpy()[table["time"].to_numpy() >= 100.0][0]
        assert value == frozen
        return
    true = float(sizes[sensor.removesuffix("_r")][kind])
    _, low, high = verdict.fault.parameters[PARAMETER[kind]]
    assert low <= true <= high, (true, verdict.fault.parameters)


def test_the_paper_fault_gives_table_ii(model: IdentifiedModel, supervision_run: Response) -> None:
    table = measure(supervision_run, [parse_fault("ia_r:bias=200@120")], seed=2)
    verdict = diagnose(table, model, THRUSTER)
    assert verdict.groups == ("MVa", "MVr", "MVa'", "MVr'")
    assert verdict.matrix == [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]
    assert (verdict.faulty_group, verdict.faulty_device) == ("MVa'", "ia_r")


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_ten_minutes_of_steps_without_fault_are_healthy(model: IdentifiedModel, seed: int) -> None:
    run = simulate(StepTest(levels=(0.4, 0.8, -0.5, 0.1, 0.95, 0.6, -0.2), dwell=30.0), 600.0)
    verdict = diagnose(measure(run, seed=seed), model, THRUSTER)
    assert verdict.status == "healthy", verdict.explanation
    assert verdict.detected_at is None and verdict.faulty_device is None


def test_ten_minutes_of_station_keeping_without_fault_are_healthy(model: IdentifiedModel) -> None:
    run = simulate(StationKeeping(seed=5), 600.0)
    assert diagnose(measure(run, seed=5), model, THRUSTER).status == "healthy"


@pytest.mark.parametrize(
    "faults",
    [
        ("ia:bias=150@100", "n_r:bias=0.05@100"),
        ("va_r:gain=1.04@100", "n:drift=0.001@100"),
        ("ia:bias=150@100", "ia_r:bias=-150@100"),
        ("va:bias=30@100", "ia:gain=1.05@100"),
        ("n:stuck@100", "n_r:bias=0.05@100"),
    ],
)
def test_two_simultaneous_faults_never_blame_a_healthy_device(
    model: IdentifiedModel, supervision_run: Response, faults: tuple[str, str]
) -> None:
    verdict = diagnose(measure(supervision_run, [parse_fault(f) for f in faults], seed=3), model,
                       THRUSTER)
    faulty = {f.split(":")[0] for f in faults}
    assert verdict.status in ("ambiguous", "isolated")
    if verdict.status == "isolated":
        assert verdict.faulty_device in faulty
    else:
        assert verdict.faulty_device is None
        assert set(verdict.candidates) & faulty


def test_an_hour_of_station_keeping_with_transients_raises_no_alarm(
    model: IdentifiedModel,
) -> None:
    run = simulate(StationKeeping(demand=0.45, variation=0.15, correlation=15.0, seed=8), 3600.0)
    verdict = diagnose(measure(run, seed=8), model, THRUSTER)
    assert verdict.status == "healthy", verdict.statistics


def test_a_fault_present_from_the_start_is_never_guessed_under_an_unmeasured_load(
    model: IdentifiedModel, supervision_run: Response
) -> None:
    """Without fault-free data the load's variation cannot be learnt: which twin is
    wrong stays open (both candidates named); at the quay, where every pair of groups
    is tested, the same recording is isolated before the whitening window fills."""
    table = measure(supervision_run, [parse_fault("n:bias=0.05@0")], seed=3)
    verdict = diagnose(table, model, THRUSTER)
    assert verdict.status == "ambiguous" and set(verdict.candidates) == {"n", "n_r"}
    assert "fault-free" in verdict.explanation
    quay = diagnose(table, model, THRUSTER, settings=DetectionSettings(unmeasured_load=False))
    assert (quay.status, quay.faulty_device) == ("isolated", "n")
