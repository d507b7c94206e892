"""The plant simulator against the paper's equations and published propeller data."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dpfdi.plant import Ramp, StationKeeping, StepTest, ThrusterParameters, simulate
from dpfdi.plant.propeller import open_water_coefficients, propeller_loads
from dpfdi.plant.thruster import state_derivative


def test_open_water_coefficients_at_bollard_match_the_reference_values() -> None:
    p = ThrusterParameters()
    assert open_water_coefficients(0.0, 1.0, p) == pytest.approx((0.445, 0.0666))
    assert open_water_coefficients(0.0, -1.0, p) == pytest.approx((0.347, 0.0628))


def test_thrust_and_torque_fall_with_advance_ratio_as_the_linear_curves() -> None:
    p = ThrusterParameters()
    kt, kq = open_water_coefficients(0.6632, 1.0, p)
    # Linear curves of the reference: K_T 0.4566 → 0.1798, K_Q 0.0700 → 0.0312 over J 0 → 0.6632.
    assert kt == pytest.approx(0.445 * 0.1798 / 0.4566, rel=0.05)
    assert kq == pytest.approx(0.0666 * 0.0312 / 0.0700, rel=0.05)


def test_reverse_rotation_reverses_thrust_and_torque_with_astern_coefficients() -> None:
    p = ThrusterParameters()
    thrust, torque = propeller_loads(-1.5, 0.0, p)
    assert thrust == pytest.approx(-0.347 * 1025 * 4**4 * 1.5**2)
    assert torque == pytest.approx(-0.0628 * 1025 * 4**5 * 1.5**2)


def test_bollard_torque_and_thrust_at_rated_speed_are_those_of_a_4_mw_thruster() -> None:
    p = ThrusterParameters()
    thrust, torque = propeller_loads(p.rated_speed, 0.0, p)
    assert torque == pytest.approx(296e3, rel=0.01)
    assert thrust == pytest.approx(490e3, rel=0.05)
    assert torque * 2 * math.pi * p.rated_speed == pytest.approx(3.8e6, rel=0.05)


def test_steady_state_satisfies_the_shaft_balance() -> None:
    p = ThrusterParameters()
    run = simulate(StepTest(levels=(0.6,), dwell=100.0), 60.0, p)
    n = run.speed[-1]
    _, torque = propeller_loads(n, 0.0, p)
    expected = p.drive_gain * 0.6 * p.rated_torque
    assert torque + p.friction * 2 * math.pi * n == pytest.approx(expected, rel=1e-4)
    rate = state_derivative(0.0, (run.torque[-1], n, 0.0), (0.6 * p.rated_torque, 0.0), p)
    assert rate[1] == pytest.approx(0, abs=1e-4)


def test_current_and_voltage_are_physical_consequences_of_torque_and_speed() -> None:
    p = ThrusterParameters()
    run = simulate(StepTest(), 120.0, p)
    assert np.allclose(run.current * p.torque_per_ampere, run.torque)
    emf = p.emf_per_speed * run.speed
    assert np.allclose(run.voltage, emf + p.armature_resistance * run.current)
    # Power balance: electrical power = mechanical power + copper loss.
    mechanical = run.torque * 2 * math.pi * run.speed
    copper = p.armature_resistance * run.current**2
    assert np.allclose(run.voltage * run.current, mechanical + copper, rtol=1e-9, atol=1e-3)


def test_rk4_converges_with_smaller_steps() -> None:
    coarse = simulate(StepTest(), 120.0, steps_per_sample=2)
    fine = simulate(StepTest(), 120.0, steps_per_sample=20)
    assert np.max(np.abs(coarse.speed - fine.speed)) < 1e-4


def test_drive_follows_the_first_order_lag_of_eq_14() -> None:
    p = ThrusterParameters()
    run = simulate(StepTest(levels=(0.5,), dwell=100.0), 5.0, p, steps_per_sample=20)
    target = 0.5 * p.rated_torque * p.drive_gain
    k = int(p.drive_time_constant * 10)
    # The set-point is applied from the first sample; one time constant later Q = 63 %.
    assert run.torque[k] == pytest.approx(target * (1 - math.exp(-1)), rel=1e-3)


def test_free_running_vessel_accelerates_and_changes_the_advance_ratio() -> None:
    p = replace(ThrusterParameters(), held=False)
    run = simulate(StepTest(levels=(0.8,), dwell=1000.0), 200.0, p)
    assert run.surge[-1] > 0.5
    held = simulate(StepTest(levels=(0.8,), dwell=1000.0), 200.0)
    # Positive inflow unloads the propeller: it turns faster for the same torque.
    assert run.speed[-1] > held.speed[-1]
    assert np.all(held.surge == 0.0)


@pytest.mark.parametrize("profile", [StepTest(), Ramp(), StationKeeping(seed=4)])
def test_profiles_stay_within_the_drive_limits(profile: object) -> None:
    p = ThrusterParameters()
    run = simulate(profile, 300.0, p)  # type: ignore[arg-type]
    assert np.all(np.isfinite(run.speed))
    assert np.max(np.abs(run.setpoint)) <= p.torque_limit


def test_step_test_runs_in_both_directions() -> None:
    run = simulate(StepTest(), 600.0)
    assert run.speed.min() < -1.0 and run.speed.max() > 1.8
