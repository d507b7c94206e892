"""The pump example end to end, from its configuration file alone.

No Python model code: ``configs/pump.toml`` describes the pump with expressions and
:mod:`dpfdi.plant.pump` simulates it. The model is identified from a fault-free run, then
seeded faults are diagnosed: a temperature sensor (a twin, read by one group) is isolated to
the device, while the flow (no twin, read by both hydraulic groups) is never blamed on a
single device.
"""

from __future__ import annotations

import numpy as np
import pytest

from dpfdi.configuration import PlantConfig, example_text, load_config
from dpfdi.diagnosis import diagnose
from dpfdi.filters import GaussianSmoother
from dpfdi.identify import IdentifiedModel, identify
from dpfdi.plant import Response
from dpfdi.plant.pump import PumpParameters, simulate_pump
from dpfdi.redundancy import System
from dpfdi.sensors import Bias, Fault, Gain
from dpfdi.sensors.pump import PUMP_INSTRUMENTS, measure_pump

FAULT_START = 300.0


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> PlantConfig:
    path = tmp_path_factory.mktemp("pump") / "pump.toml"
    path.write_text(example_text("pump"), encoding="utf-8")
    return load_config(path)


@pytest.fixture(scope="module")
def system(config: PlantConfig) -> System:
    return config.system()


@pytest.fixture(scope="module")
def model(system: System) -> IdentifiedModel:
    table = measure_pump(simulate_pump(1200.0), seed=1)
    return identify(table, system, source="pump identification run")


@pytest.fixture(scope="module")
def supervision_run() -> Response:
    return simulate_pump(600.0)


def test_the_simulator_reads_the_configured_instruments(config: PlantConfig) -> None:
    declared = {i.name: (i.unit, i.noise) for i in config.instruments}
    assert declared == {i.name: (i.unit, i.noise) for i in PUMP_INSTRUMENTS}
    table = measure_pump(simulate_pump(10.0))
    assert tuple(table.columns) == config.columns()
    for instrument in config.instruments:
        low, high = instrument.range
        assert table[instrument.column].between(low, high).all()


def test_the_configured_functions_are_the_simulated_physics(system: System) -> None:
    run = simulate_pump(1200.0)
    true = PumpParameters().true_parameters
    theta = np.array([true[name] for name in system.parameter_names])
    smoother = GaussianSmoother()
    signals = {"i": run.current, "u": run.voltage, "q": run.flow, "p": run.pressure,
               "t1": run.temperature, "t2": run.temperature}
    inside = slice(smoother.margin, -smoother.margin)
    expected = smoother.smooth(run.shaft_power)[inside]
    for group in system.groups:
        inputs = {role: signals[device] for role, device in group.sensors.items()}
        function = system.functions[group.function]
        value = function.evaluate(inputs, theta[system.parameter_slice(group.function)], smoother)
        np.testing.assert_allclose(value[inside], expected, rtol=1e-9)
    # The temperature matters: the efficiency changes by about 0.5 %/°C mid-range.
    per_degree = -true["hydraulic.b"] / (true["hydraulic.a"] + 40.0 * true["hydraulic.b"])
    assert 0.004 < per_degree < 0.006
    assert 20.0 <= run.temperature.min() < 21.0 and 59.0 < run.temperature.max() <= 60.0
    assert 50e3 < run.shaft_power.mean() < 200e3


def test_identification_without_twin_groups_finds_the_true_parameters(
    model: IdentifiedModel, system: System
) -> None:
    # P_el's instruments have no twins, so no group has a twin group: identification
    # falls back to plain least squares and must still recover the parameters.
    assert model.parameter_names == ("electrical.r", "hydraulic.a", "hydraulic.b", "hydraulic.c")
    true = PumpParameters().true_parameters
    low, high = model.interval(0.999)
    for k, name in enumerate(model.parameter_names):
        assert low[k] < true[name] < high[k], name
        assert model.parameters[name] == pytest.approx(true[name], rel=0.02), name
    assert model.noise["t1"] == pytest.approx(0.3, rel=0.05)
    assert model.noise["q"] == 0.0002  # declared: no twin to estimate it from


def test_a_fault_free_run_is_healthy(
    model: IdentifiedModel, config: PlantConfig, supervision_run: Response
) -> None:
    table = measure_pump(supervision_run, seed=2)
    verdict = diagnose(table, model, system=config.system(), settings=config.detection())
    assert verdict.status == "healthy", verdict.explanation
    assert verdict.matrix == [[1, 1, 1], [1, 1, 1], [1, 1, 1]]


@pytest.mark.parametrize(("sensor", "group", "size"), [("t1", "P_hyd1", 5.0),
                                                       ("t1", "P_hyd1", -5.0),
                                                       ("t2", "P_hyd2", 5.0)])
def test_a_temperature_bias_is_isolated_to_its_sensor(
    model: IdentifiedModel, config: PlantConfig, supervision_run: Response,
    sensor: str, group: str, size: float,
) -> None:
    table = measure_pump(supervision_run, [Bias(sensor, FAULT_START, size=size)], seed=3)
    verdict = diagnose(table, model, system=config.system(), settings=config.detection())
    assert verdict.status == "isolated", verdict.explanation
    assert verdict.faulty_device == sensor and verdict.faulty_group == group
    faulty = verdict.groups.index(group)
    expected = [[1 if faulty not in (i, j) or i == j else 0 for j in range(3)] for i in range(3)]
    assert verdict.matrix == expected
    assert verdict.detected_at is not None and verdict.isolated_at is not None
    assert FAULT_START <= verdict.detected_at < FAULT_START + 10.0
    assert verdict.isolated_at - verdict.detected_at <= config.detection().horizon
    assert verdict.fault is not None and verdict.fault.kind == "bias"
    assert verdict.fault.parameters["size"][0] == pytest.approx(size, abs=0.1)


@pytest.mark.parametrize(
    "fault",
    [Gain("q", FAULT_START, factor=1.05), Bias("q", FAULT_START, size=0.01),
     Bias("p", FAULT_START, size=2e4), Bias("i", FAULT_START, size=10.0)],
    ids=lambda fault: f"{fault.sensor}-{fault.kind}",
)
def test_a_fault_on_an_untwinned_sensor_is_detected_but_not_blamed_on_one_device(
    model: IdentifiedModel, config: PlantConfig, supervision_run: Response, fault: Fault
) -> None:
    # q and p are read by both hydraulic groups, which then disagree with P_el alone:
    # the pattern of a fault in P_el, whose instruments have no twin to confirm it.
    table = measure_pump(supervision_run, [fault], seed=4)
    verdict = diagnose(table, model, system=config.system(), settings=config.detection())
    assert verdict.status == "ambiguous", verdict.explanation
    assert verdict.faulty_device is None
    assert fault.sensor in verdict.candidates
    assert verdict.detected_at is not None
    assert FAULT_START <= verdict.detected_at < FAULT_START + 10.0
    assert verdict.matrix == [[1, 0, 0], [0, 1, 1], [0, 1, 1]]

