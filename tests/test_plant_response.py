"""Every plant: one signature f(t, x, u, params), one integrator, one response type."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from dpfdi.configuration.sections import SIMULATORS
from dpfdi.plant import (
    Response,
    StepTest,
    ThrusterParameters,
    pump,
    simulate,
    simulate_vessel,
    thruster,
)
from dpfdi.plant.integrate import rk4_step
from dpfdi.plant.pump import PumpParameters, PumpProfile, simulate_pump

PLANTS: dict[str, Callable[[], Response[Any]]] = {
    "thruster": lambda: simulate(StepTest(), 20.0),
    "pump": lambda: simulate_pump(20.0),
    "vessel": lambda: simulate_vessel(20.0, "calm", seed=1),
}


@pytest.mark.parametrize("plant", PLANTS)
def test_every_plant_returns_a_response_with_named_signals(plant: str) -> None:
    run = PLANTS[plant]()
    assert isinstance(run, Response)
    groups = [set(run.states), set(run.inputs), set(run.outputs)]
    assert all(groups) and not (groups[0] & groups[1] or groups[0] & groups[2]
                                or groups[1] & groups[2])
    for name in run:
        assert run[name] is getattr(run, name)
        assert len(run[name]) == len(run.time) == 200
    assert run.sample_rate == 10.0
    # What a configuration's instrument may read of this simulator, the response has.
    assert set(SIMULATORS.get(plant, ())) <= set(run)


def test_the_thruster_simulation_is_the_one_integrator_stepping_its_derivative() -> None:
    p = ThrusterParameters()
    run = simulate(StepTest(levels=(0.5,), dwell=60.0), 1.0, p, steps_per_sample=1)
    state: tuple[float, ...] = (0.0, 0.0, 0.0)
    for k in range(len(run.time) - 1):
        u = (float(run.setpoint[k]), 0.0)
        state = rk4_step(thruster.state_derivative, float(run.time[k]), state, u, p, 0.1)
        assert state == (run.torque[k + 1], run.speed[k + 1], run.surge[k + 1])
    outputs = thruster.outputs(0.0, state, (0.0, 0.0), p)
    assert outputs == (run.thrust[-1], run.propeller_torque[-1], run.current[-1],
                       run.voltage[-1])


def test_the_pump_lags_are_the_exact_solution_of_its_derivative() -> None:
    p = PumpParameters()
    run = simulate_pump(60.0, PumpProfile(), p)
    state = (float(run.speed_fraction[0]), float(run.flow_fraction[0]))
    substeps = 20
    for k in range(len(run.time) - 1):
        u = (float(run.speed_setpoint[k]), float(run.flow_setpoint[k]),
             float(run.temperature[k]))
        for _ in range(substeps):
            state = rk4_step(pump.state_derivative, 0.0, state, u, p, 0.1 / substeps)
    assert state == pytest.approx((run.speed_fraction[-1], run.flow_fraction[-1]), abs=1e-12)
    signals = pump.outputs(run.time, (run.speed_fraction, run.flow_fraction),
                           (run.speed_setpoint, run.flow_setpoint, run.temperature), p)
    for name, values in zip(pump.OUTPUTS, signals, strict=True):
        assert np.array_equal(values, run[name])


def test_a_response_refuses_a_signal_twice_or_of_another_length() -> None:
    time = np.arange(4.0)
    with pytest.raises(ValueError, match="'speed' is in two groups"):
        Response(time, {"speed": time}, {}, {"speed": time}, None)
    with pytest.raises(ValueError, match="'flow' has 3 samples, the time 4"):
        Response(time, {"speed": time}, {}, {"flow": time[:3]}, None)
    run = Response(time, {"speed": time}, {"valve": time}, {}, None)
    with pytest.raises(KeyError, match="no signal 'flow'; it has speed, valve"):
        run["flow"]
    assert "valve" in run and "flow" not in run
