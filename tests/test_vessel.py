"""The DP vessel: four-quadrant propellers, weather, DP loop and the four thrusters' records."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dpfdi.errors import ConfigError
from dpfdi.plant import Response, StepTest, ThrusterParameters, simulate
from dpfdi.plant.dp_control import DPController, ThrustAllocation
from dpfdi.plant.environment import Weather, weather_series
from dpfdi.plant.layout import ThrusterLayout
from dpfdi.plant.propeller import propeller_loads
from dpfdi.plant.quadrants import (
    COEFFICIENT_SCALE,
    fit_four_quadrant,
    four_quadrant_loads,
    linear_curve_error,
    pitch_angle,
)
from dpfdi.plant.vessel import Fouling, simulate_vessel, thruster_response
from dpfdi.sensors import COLUMNS, Bias, measure, measure_vessel

RHO, D = 1025.0, 4.0
SETTLED = 60.0  # seconds


@pytest.fixture(scope="module")
def moderate() -> Response:
    return simulate_vessel(600.0, "moderate", seed=3)


@pytest.fixture(scope="module")
def fouled() -> Response:
    return simulate_vessel(600.0, "moderate", seed=3, fouling=Fouling("T3", duration=600.0))


# Four-quadrant propeller ---------------------------------------------------------------------


def test_four_quadrant_loads_match_the_published_bollard_coefficients_ahead_and_astern() -> None:
    # REFERENCE §1: K_T0 / K_Q0 = 0.445 / 0.0666 ahead, 0.347 / 0.0628 astern, at J = 0.
    p = ThrusterParameters()
    thrust, torque = four_quadrant_loads(2.05, 0.0, p)
    assert float(thrust) == pytest.approx(0.445 * RHO * D**4 * 2.05**2, rel=1e-9)
    assert float(torque) == pytest.approx(0.0666 * RHO * D**5 * 2.05**2, rel=1e-9)
    thrust, torque = four_quadrant_loads(-2.05, 0.0, p)
    assert float(thrust) == pytest.approx(-0.347 * RHO * D**4 * 2.05**2, rel=1e-9)
    assert float(torque) == pytest.approx(-0.0628 * RHO * D**5 * 2.05**2, rel=1e-9)
    # The published bollard pull of the 4 MW thruster: T = 490 kN, Q = 295 kN·m at 2.05 rev/s.
    thrust, torque = four_quadrant_loads(2.05, 0.0, p)
    assert float(thrust) == pytest.approx(490e3, rel=0.01)
    assert float(torque) == pytest.approx(295e3, rel=0.01)


def test_fourier_series_at_beta_zero_and_180_degrees_gives_the_coefficients() -> None:
    curves = fit_four_quadrant(ThrusterParameters())
    assert float(curves.thrust_coefficient(0.0)) == pytest.approx(0.445 * COEFFICIENT_SCALE)
    assert float(curves.torque_coefficient(0.0)) == pytest.approx(0.0666 * COEFFICIENT_SCALE)
    assert float(curves.thrust_coefficient(math.pi)) == pytest.approx(-0.347 * COEFFICIENT_SCALE)
    assert float(curves.torque_coefficient(math.pi)) == pytest.approx(-0.0628 * COEFFICIENT_SCALE)


def test_fit_follows_the_linear_open_water_curves_in_the_first_quadrant() -> None:
    kt_error, kq_error = linear_curve_error(ThrusterParameters())
    assert kt_error < 2e-4 and kq_error < 3e-5
    # And the single-thruster model (linear K_T, K_Q) agrees with it, ahead and astern.
    p = ThrusterParameters()
    for speed in (2.0, -2.0):
        for advance in np.linspace(0.0, 0.6, 7) * speed * D:
            linear = propeller_loads(speed, advance, p)
            quadrant = four_quadrant_loads(speed, advance, p)
            assert float(quadrant[0]) == pytest.approx(linear[0], rel=2e-3, abs=100.0)
            assert float(quadrant[1]) == pytest.approx(linear[1], rel=2e-3, abs=20.0)


@pytest.mark.parametrize(
    ("speed", "advance", "thrust_sign", "quadrant"),
    [
        (1.5, 1.0, 1.0, "1st: ahead, inflow from ahead"),
        (-1.5, 1.0, -1.0, "2nd: astern, inflow from ahead"),
        (-1.5, -1.0, -1.0, "3rd: astern, inflow from astern"),
        (1.5, -1.0, 1.0, "4th: ahead, inflow from astern"),
    ],
)
def test_thrust_and_torque_follow_the_rotation_in_every_quadrant(
    speed: float, advance: float, thrust_sign: float, quadrant: str
) -> None:
    p = ThrusterParameters()
    thrust, torque = (float(x) for x in four_quadrant_loads(speed, advance, p))
    bollard_thrust, _ = (float(x) for x in four_quadrant_loads(speed, 0.0, p))
    assert math.copysign(1.0, thrust) == thrust_sign, quadrant
    assert math.copysign(1.0, torque) == thrust_sign, quadrant
    # Inflow from where the propeller pushes from unloads it; from the other side loads it.
    moving_with_thrust = advance * speed > 0
    assert (abs(thrust) < abs(bollard_thrust)) == moving_with_thrust, quadrant


def test_locked_propeller_drags_downstream_and_windmills() -> None:
    p = ThrusterParameters()
    thrust, torque = four_quadrant_loads(0.0, 2.0, p)  # water from ahead, shaft stopped
    assert float(thrust) < 0 and float(torque) < 0
    thrust, torque = four_quadrant_loads(0.0, -2.0, p)
    assert float(thrust) > 0 and float(torque) > 0
    assert four_quadrant_loads(0.0, 0.0, p) == (0.0, 0.0)


def test_coefficients_are_continuous_around_all_four_quadrants() -> None:
    curves = fit_four_quadrant(ThrusterParameters())
    beta = np.linspace(-math.pi, math.pi, 3601)
    for values in (curves.thrust_coefficient(beta), curves.torque_coefficient(beta)):
        assert np.all(np.isfinite(values))
        step = np.max(np.abs(np.diff(values)))
        assert step < 0.005 * np.max(np.abs(values))
        assert values[0] == pytest.approx(values[-1])  # periodic through ±180°


def test_loads_are_finite_and_continuous_as_the_shaft_reverses_under_inflow() -> None:
    p = ThrusterParameters()
    speed = np.linspace(-1.0, 1.0, 2001)
    for advance in (1.0, -1.0):
        thrust, torque = four_quadrant_loads(speed, np.full(speed.size, advance), p)
        assert np.all(np.isfinite(thrust)) and np.all(np.isfinite(torque))
        assert np.max(np.abs(np.diff(thrust))) < 1e3  # N per 0.001 rev/s
        assert np.max(np.abs(np.diff(torque))) < 1e3
        assert np.all(np.diff(torque) > 0)  # more speed, more load torque


def test_pitch_angle_is_eq_20() -> None:
    beta = pitch_angle([1.0, -1.0], [1.0, 1.0], 4.0)
    assert beta == pytest.approx([math.atan2(1.0, 0.7 * math.pi * 4.0),
                                  math.atan2(-1.0, 0.7 * math.pi * 4.0)])


# Weather, allocation --------------------------------------------------------------------------


def test_weather_presets_grow_from_calm_to_rough_and_bad_values_fail_fast() -> None:
    calm, moderate, rough = (Weather.preset(n) for n in ("calm", "moderate", "rough"))
    for field in ("wind_speed", "current_speed", "wave_height"):
        assert getattr(calm, field) < getattr(moderate, field) < getattr(rough, field)
    with pytest.raises(ConfigError, match="stormy"):
        Weather.preset("stormy")
    with pytest.raises(ConfigError, match="wind_speed"):
        Weather(wind_speed=-1.0)
    with pytest.raises(ConfigError, match="duration"):
        Fouling("T1", duration=0.0)


def test_gusts_have_the_stated_intensity_and_time_constant() -> None:
    weather = Weather.preset("moderate")
    series = weather_series(weather, np.arange(0.0, 20_000.0, 0.5), seed=5)
    gust = series.wind_speed - weather.wind_speed
    assert gust.std() == pytest.approx(weather.turbulence_intensity * weather.wind_speed, rel=0.1)
    lag = int(round(weather.gust_time_constant / 0.5))
    correlation = np.corrcoef(gust[:-lag], gust[lag:])[0, 1]
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.06)
    assert np.all(series.drift_envelope >= 0) and series.drift_envelope.mean() == pytest.approx(
        1.0, abs=0.15
    )


def test_unsaturated_allocation_delivers_the_demanded_force() -> None:
    layout = ThrusterLayout()
    allocation = ThrustAllocation(layout)
    for demand in ([100e3, 0, 0], [0, 150e3, 0], [0, 0, 5e6], [-50e3, 80e3, -2e6]):
        thrust = allocation.allocate(np.array(demand, dtype=float))
        assert layout.effective_configuration @ thrust == pytest.approx(demand, abs=1e-3)
    saturated = allocation.allocate(np.array([5e6, 0.0, 0.0]))
    assert np.all(saturated <= allocation.ahead_limit + 1e-6)


# The vessel in closed loop --------------------------------------------------------------------


def test_vessel_holds_station_in_moderate_weather(moderate: Response) -> None:
    settled = moderate.time >= SETTLED
    north, east, heading = moderate.position[settled].T
    assert np.max(np.hypot(north, east)) < 3.0
    assert np.degrees(np.max(np.abs(heading))) < 3.0
    assert np.max(np.abs(moderate.velocity[:, :2])) < 0.2


def test_thrusters_advance_ratio_varies(moderate: Response) -> None:
    ratio = moderate.advance_ratio
    assert np.all(np.nanstd(ratio, axis=0) > 0.003)
    assert np.all(np.nanmax(np.abs(ratio), axis=0) > 0.05)
    assert np.all(np.std(moderate.advance_speed, axis=0) > 0.005)


def test_thrust_opposes_the_mean_environmental_force(moderate: Response) -> None:
    environment = moderate.environmental_force.mean(axis=0)
    thrusters = moderate.thruster_force.mean(axis=0)
    assert np.dot(environment[:2], thrusters[:2]) < 0
    assert thrusters == pytest.approx(-environment, rel=0.05)
    # The weather comes from starboard of the bow: it pushes the vessel aft and to port.
    assert environment[0] < 0 and environment[1] < 0


def test_every_shaft_delivers_power_to_the_water_and_the_drive_balance_holds(
    moderate: Response,
) -> None:
    power = (2.0 * math.pi * moderate.speed * moderate.propeller_torque).mean(axis=0)
    assert np.all(power > 0)
    for k in range(4):
        run = thruster_response(moderate, k)
        p = run.parameters
        assert np.allclose(run.current * p.torque_per_ampere, run.torque)
        assert np.allclose(run.voltage, p.emf_per_speed * run.speed
                           + p.armature_resistance * run.current)


def test_one_azimuth_turns_both_ways_so_all_quadrants_are_visited(moderate: Response) -> None:
    speed = moderate.speed[:, 3]
    assert speed.min() < -0.2 and speed.max() > 0.1


def test_fouling_raises_the_torque_needed_for_the_same_thrust(
    moderate: Response, fouled: Response
) -> None:
    late = moderate.time >= 480.0
    k = 2
    assert fouled.torque_factor[-1, k] == pytest.approx(1.1, abs=1e-3)
    clean_ratio = moderate.propeller_torque[late, k].mean() / moderate.thrust[late, k].mean()
    fouled_ratio = fouled.propeller_torque[late, k].mean() / fouled.thrust[late, k].mean()
    assert fouled_ratio / clean_ratio > 1.07
    # The DP loop still gets its thrust, by asking the fouled drive for more torque.
    assert fouled.thrust[late, k].mean() == pytest.approx(moderate.thrust[late, k].mean(), rel=0.02)
    assert fouled.setpoint[late, k].mean() > 1.05 * moderate.setpoint[late, k].mean()
    for other in (0, 1, 3):
        assert np.all(fouled.torque_factor[:, other] == 1.0)


def test_one_step_per_sample_is_converged() -> None:
    coarse = simulate_vessel(60.0, "rough", seed=2)
    fine = simulate_vessel(60.0, "rough", seed=2, steps_per_sample=4)
    assert np.max(np.abs(coarse.speed - fine.speed)) < 1e-4
    assert np.max(np.abs(coarse.position - fine.position)) < 1e-6


def test_same_seed_same_run_other_seed_other_gusts() -> None:
    first = simulate_vessel(30.0, "moderate", seed=7)
    again = simulate_vessel(30.0, "moderate", seed=7)
    other = simulate_vessel(30.0, "moderate", seed=8)
    assert np.array_equal(first.setpoint, again.setpoint)
    assert not np.array_equal(first.wind_force, other.wind_force)


def test_rougher_weather_needs_more_thrust() -> None:
    calm = simulate_vessel(120.0, "calm", seed=1)
    rough = simulate_vessel(120.0, "rough", seed=1)
    calm_force = np.linalg.norm(calm.thruster_force[:, :2].mean(axis=0))
    rough_force = np.linalg.norm(rough.thruster_force[:, :2].mean(axis=0))
    assert rough_force > 4 * calm_force


def test_wind_feedforward_is_optional() -> None:
    weather = replace(Weather.preset("moderate"), turbulence_intensity=0.0)
    run = simulate_vessel(30.0, weather, seed=1, controller=DPController(wind_feedforward=False))
    assert np.max(np.abs(run.position[:, :2])) < 1.0


# Records --------------------------------------------------------------------------------------


def test_each_thruster_is_a_plant_run_that_the_instruments_read(moderate: Response) -> None:
    run = thruster_response(moderate, "T3")
    assert isinstance(run, Response)
    assert list(run) == list(simulate(StepTest(), 1.0))
    assert np.array_equal(run.speed, thruster_response(moderate, 2).speed)
    # V_A = inflow + (1 - w)·surge, as in the single thruster's model.
    advance = run.inflow + (1.0 - run.parameters.wake_fraction) * run.surge
    assert np.allclose(advance, moderate.advance_speed[:, 2], rtol=0, atol=1e-12)
    table = measure(run, seed=1)
    assert list(table.columns) == list(COLUMNS)
    assert len(table) == 6000
    with pytest.raises(ConfigError, match="T9"):
        thruster_response(moderate, "T9")


def test_table_has_the_documented_columns_and_faults_land_on_their_thruster(
    moderate: Response,
) -> None:
    table = measure_vessel(moderate, {"T2": [Bias("ia_r", start=300.0, size=200.0)]}, seed=4)
    expected = ["time"] + [f"T{k}.{c}" for k in range(1, 5) for c in COLUMNS[1:]]
    assert list(table.columns) == expected
    assert len(table) == len(moderate.time)
    late = table["time"] >= 300.0
    offset = (table["T2.ia_r"] - table["T2.ia"])[late].mean()
    assert offset == pytest.approx(200.0, abs=5.0)
    assert abs((table["T1.ia_r"] - table["T1.ia"])[late].mean()) < 5.0
    assert np.array_equal(table["T3.sp_q"].to_numpy(), moderate.setpoint[:, 2])
    # Each thruster has its own noise.
    noise_one = table["T1.n"] - moderate.speed[:, 0]
    noise_two = table["T2.n"] - moderate.speed[:, 1]
    assert not np.allclose(noise_one, noise_two)
