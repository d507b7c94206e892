"""A DP vessel with four thrusters holding station: 3-DOF hull, thrusters, weather, DP loop.

State: position and heading ``eta = (north, east, psi)``, body velocity
``nu = (u, v, r)``, and per thruster the drive torque ``Q`` and shaft speed ``n``.

* Hull: ``M·nu_dot = tau_thrusters + tau_wind + tau_waves + tau_current(nu - nu_c)``,
  ``eta_dot = R(psi)·nu`` (:mod:`dpfdi.plant.hull`, :mod:`dpfdi.plant.environment`).
* Thrusters, each with the paper's equations: drive (14)
  ``T_c·dQ/dt = K_Y·SP_Q - Q``; shaft (24) ``2·pi·I_s·dn/dt = Q - K_F·2·pi·n - Q_p``
  with the four-quadrant ``Q_p`` (:mod:`dpfdi.plant.quadrants`). The advance speed
  is ``V_A = (1 - w)·V_axis``, ``V_axis`` the velocity relative to the water of the
  hull at the thruster along its axis: ``(u_r - r·y)·cos a + (v_r + r·x)·sin a``
  (for a tunnel thruster the sway and yaw-induced flow through the tunnel). The
  force ``(1 - t_T)·T`` acts at the thruster's position along its axis.
* DP loop (:mod:`dpfdi.plant.dp_control`) at the sample rate; set-points, wind
  and wave loads are held over each sample interval, the current load and the
  thrusters are evaluated at every RK4 stage.

The RK4 integration is vectorised over the thrusters. One step per 0.1 s sample
is accurate: the fastest time constants (drive 0.5 s, shaft about 0.5 s at full
speed) give ``h·lambda ≈ 0.2``, a local RK4 error of order 1e-6.

The vessel starts at rest on its set-point with the DP loop in steady state for
the mean weather (unfouled): the integral holds the demand whose thrusts cancel
the mean load, and each shaft turns at its balance speed at the advance speed
the current gives, so a run has no start-up transient.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError
from dpfdi.plant.dp_control import (
    DPController,
    DPGains,
    ThrustAllocation,
    clamp_integral,
    control_force,
)
from dpfdi.plant.environment import (
    Weather,
    current_load,
    current_velocity,
    wave_drift_load,
    weather_series,
    wind_load,
)
from dpfdi.plant.hull import VesselParameters
from dpfdi.plant.inflow import Inflow
from dpfdi.plant.integrate import rk4_step
from dpfdi.plant.layout import ThrusterLayout
from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.quadrants import PropellerBank
from dpfdi.plant.response import Response
from dpfdi.plant.vessel_dynamics import VesselDynamics, state_derivative, steady_speed

__all__ = [
    "Fouling",
    "ThrusterLayout",
    "VesselParameters",
    "VesselSetup",
    "simulate_vessel",
    "thruster_response",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Fouling:
    """Slow fouling of one propeller: K_Q and K_T grow linearly in time.

    The factors ``1 + torque_increase·s`` on K_Q and ``1 + thrust_increase·s``
    on K_T, with ``s`` rising from 0 at ``start`` to 1 after ``duration``. Equal
    factors on both would leave the bollard torque per thrust unchanged (only the
    speed would fall), so the default raises K_Q alone: the same thrust then
    needs 10 % more torque, as a fouled blade's friction drag does.

    >>> f = Fouling("T3")
    >>> f.factors(np.array([0.0, 1800.0, 3600.0, 7200.0]))[1]
    array([1.  , 1.05, 1.1 , 1.1 ])
    """

    thruster: int | str
    torque_increase: float = 0.10
    thrust_increase: float = 0.0
    duration: float = 3600.0
    start: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"fouling duration must be positive, got {self.duration!r}")
        for name in ("torque_increase", "thrust_increase", "start"):
            value = getattr(self, name)
            if not math.isfinite(value) or (name != "start" and value <= -1.0):
                raise ConfigError(f"fouling {name} out of range: {value!r}")

    def factors(self, time: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Thrust and torque factors at ``time``."""
        progress = np.clip((np.asarray(time, dtype=float) - self.start) / self.duration, 0, 1)
        return 1.0 + self.thrust_increase * progress, 1.0 + self.torque_increase * progress


@dataclass(frozen=True)
class VesselSetup:
    """What a vessel was simulated with: the parameters of its :class:`Response`."""

    vessel: VesselParameters
    layout: ThrusterLayout
    weather: Weather


def thruster_response(
    run: Response[VesselSetup], thruster: int | str
) -> Response[ThrusterParameters]:
    """One thruster's signals, as :func:`dpfdi.plant.simulate` gives them (index or name).

    ``surge`` holds the thruster's axial speed and ``inflow`` the waves' inflow, so
    ``V_A = inflow + (1 - w)·surge`` as in the single-thruster plant; ``parameters``
    are the unfouled ones.

    >>> run = simulate_vessel(2.0, "calm")
    >>> list(thruster_response(run, "T2"))  # doctest: +NORMALIZE_WHITESPACE
    ['torque', 'speed', 'surge', 'setpoint', 'inflow', 'thrust', 'propeller_torque',
     'current', 'voltage']
    """
    layout = run.parameters.layout
    k = layout.index(thruster)

    def column(name: str) -> FloatArray:
        return np.ascontiguousarray(run[name][:, k])

    return Response(
        run.time,
        states={"torque": column("torque"), "speed": column("speed"),
                "surge": column("axial_speed")},
        inputs={"setpoint": column("setpoint"), "inflow": column("inflow")},
        outputs={name: column(name)
                 for name in ("thrust", "propeller_torque", "current", "voltage")},
        parameters=layout.parameters[k],
    )


def _foulings(
    fouling: Fouling | Sequence[Fouling] | None, layout: ThrusterLayout
) -> dict[int, Fouling]:
    if fouling is None:
        return {}
    items = [fouling] if isinstance(fouling, Fouling) else list(fouling)
    chosen: dict[int, Fouling] = {}
    for item in items:
        k = layout.index(item.thruster)
        if k in chosen:
            raise ConfigError(f"thruster {layout.names[k]} has more than one fouling")
        chosen[k] = item
    return chosen


def simulate_vessel(
    duration: float,
    weather: Weather | str = "moderate",
    *,
    sample_rate: float = 10.0,
    seed: int = 0,
    fouling: Fouling | Sequence[Fouling] | None = None,
    vessel: VesselParameters | None = None,
    layout: ThrusterLayout | None = None,
    controller: DPController | None = None,
    steps_per_sample: int = 1,
) -> Response[VesselSetup]:
    """Simulate the vessel keeping station for ``duration`` seconds.

    ``weather`` is a :class:`Weather` or a preset name; ``seed`` draws its gusts
    and wave groups. Returns a :class:`~dpfdi.plant.response.Response` sampled at
    ``sample_rate`` Hz. Per-thruster signals have one column per thruster, in the
    order of ``layout.names``; the hull's three (X, Y, N or north, east, psi).

    * states: ``position`` north [m], east [m], heading psi [rad] (not wrapped);
      ``velocity`` u, v [m/s], r [rad/s] in the body frame; ``torque`` Q and
      ``speed`` n of each thruster.
    * inputs: ``setpoint`` SP_Q of each thruster (from the DP loop); the weather's
      ``wind_speed`` [m/s] and wave ``drift_envelope``; the waves' ``inflow`` at each
      propeller [m/s]; ``thrust_factor`` and ``torque_factor``, the fouling factors
      on K_T and K_Q.
    * outputs: ``thrust``, ``propeller_torque``, ``current``, ``voltage`` (T, Q_p,
      I_a, V_a); ``axial_speed``, the hull's velocity relative to the water along
      each thruster's axis [m/s]; ``advance_speed`` V_A = (1 - w)·axial_speed + inflow;
      ``advance_ratio`` J = V_A/(n·D), NaN where ``|n| < 0.05 rev/s``; ``demand``, the
      force and moment asked of the thrusters, and ``thruster_force``, what they
      deliver (X, Y, N); ``wind_force``, ``wave_force``, ``current_force`` and their
      sum ``environmental_force`` (X, Y, N) [N, N, N·m].

    :func:`thruster_response` gives one thruster's signals as a single thruster's.

    >>> run = simulate_vessel(60.0, "moderate", seed=1)
    >>> run.setpoint.shape, bool(np.abs(run.position[:, :2]).max() < 1.0)
    ((600, 4), True)
    >>> from dpfdi.sensors import measure_vessel
    >>> list(measure_vessel(run, seed=2).columns[:4])
    ['time', 'T1.sp_q', 'T1.ia', 'T1.ia_r']
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be positive, got {duration!r}")
    if not (math.isfinite(sample_rate) and sample_rate > 0):
        raise ConfigError(f"sample_rate must be positive, got {sample_rate!r}")
    if steps_per_sample < 1:
        raise ConfigError(f"steps_per_sample must be at least 1, got {steps_per_sample}")
    weather = Weather.preset(weather) if isinstance(weather, str) else weather
    vessel = vessel or VesselParameters()
    layout = layout or ThrusterLayout()
    controller = controller or DPController()
    count = int(round(duration * sample_rate))
    if count < 2:
        raise ConfigError("duration must cover at least two samples")
    time = np.arange(count) / sample_rate
    interval = 1.0 / sample_rate
    series = weather_series(weather, time, seed)
    # The waves' inflow at each propeller, its own draw per thruster.
    orbital = np.column_stack([
        Inflow(peak=weather.wave_inflow, seed=10_000 * (seed + 1) + k).advance_speed(time)
        for k in range(layout.count)
    ])
    gains = controller.gains(vessel)
    allocation = ThrustAllocation(layout)
    bank = PropellerBank(layout.parameters)
    dynamics = VesselDynamics(vessel, layout, weather, bank)
    m = layout.count
    time_list = time.tolist()

    thrust_factor = np.ones((count, m))
    torque_factor = np.ones((count, m))
    foulings = _foulings(fouling, layout)
    for k, item in foulings.items():
        thrust_factor[:, k], torque_factor[:, k] = item.factors(time)

    state, integral = _initial_state(weather, vessel, controller, gains, allocation, dynamics)
    states = np.empty((count, state.size))
    setpoints = np.empty((count, m))
    demands = np.empty((count, 3))
    wind_speed, envelope = series.wind_speed.tolist(), series.drift_envelope.tolist()
    h = interval / steps_per_sample
    for i in range(count):
        states[i] = state
        north, east, psi, u, v, r = state[:6].tolist()
        wind = wind_load(wind_speed[i], weather.wind_from, psi, vessel)
        waves = wave_drift_load(weather, envelope[i], psi, vessel)
        tau, error = control_force((north, east, psi), (u, v, r), integral, controller, gains)
        if controller.wind_feedforward:
            tau = (tau[0] - wind[0], tau[1] - wind[1], tau[2] - wind[2])
        demands[i] = tau
        setpoint = allocation.torque_setpoints(allocation.allocate(np.array(tau)))
        setpoints[i] = setpoint
        integral = clamp_integral((integral[0] + error[0] * interval,
                                   integral[1] + error[1] * interval,
                                   integral[2] + error[2] * interval), gains)
        held = dynamics.inputs(
            setpoint, (wind[0] + waves[0], wind[1] + waves[1], wind[2] + waves[2]), orbital[i],
            dynamics.fouled(thrust_factor[i], torque_factor[i]) if foulings else None,
        )
        for k in range(steps_per_sample):
            state = rk4_step(state_derivative, time_list[i] + k * h, state, held, dynamics, h)
    return _record(time, states, setpoints, demands, series.wind_speed, series.drift_envelope,
                   thrust_factor, torque_factor, weather, vessel, layout, bank, orbital)


def _initial_state(
    weather: Weather,
    vessel: VesselParameters,
    controller: DPController,
    gains: DPGains,
    allocation: ThrustAllocation,
    dynamics: VesselDynamics,
) -> tuple[FloatArray, tuple[float, float, float]]:
    """Steady state of the DP loop in the mean weather, on the set-point, at rest.

    Finds by fixed-point iteration the demand whose set-points, on shafts in
    balance at the advance speeds the current gives, deliver the thrust that
    cancels the mean load; the integral is set to hold that demand.
    """
    psi = math.radians(controller.heading)
    u_c, v_c = current_velocity(weather, psi)
    wind = np.array(wind_load(weather.wind_speed, weather.wind_from, psi, vessel))
    waves = np.array(wave_drift_load(weather, 1.0, psi, vessel))
    water = np.array(current_load(-u_c, -v_c, 0.0, vessel))
    required = -(wind + waves + water)
    advance = dynamics.advance_matrix @ np.array([-u_c, -v_c, 0.0])
    demand = required.copy()
    for _ in range(30):
        setpoint = allocation.torque_setpoints(allocation.allocate(demand))
        torque = dynamics.inputs(setpoint, (0.0, 0.0, 0.0)).target_torque
        speed = steady_speed(dynamics.bank, torque, advance)
        thrust, _ = dynamics.bank.loads(speed, advance)
        demand = demand + (required - dynamics.configuration @ thrust)
    state = np.concatenate(([controller.north, controller.east, psi, 0.0, 0.0, 0.0],
                            torque, speed))
    # At zero error and velocity the PID gives -K_i·z (body); with feed-forward the
    # demand is that minus the wind load.
    body = -(demand + (wind if controller.wind_feedforward else 0.0)) / np.array(gains.integral)
    cosine, sine = math.cos(psi), math.sin(psi)
    integral = (cosine * body[0] - sine * body[1], sine * body[0] + cosine * body[1], body[2])
    return state, clamp_integral((float(integral[0]), float(integral[1]), float(integral[2])),
                                 gains)


def _record(
    time: FloatArray,
    states: FloatArray,
    setpoints: FloatArray,
    demands: FloatArray,
    wind_speed: FloatArray,
    envelope: FloatArray,
    thrust_factor: FloatArray,
    torque_factor: FloatArray,
    weather: Weather,
    vessel: VesselParameters,
    layout: ThrusterLayout,
    bank: PropellerBank,
    orbital: FloatArray,
) -> Response[VesselSetup]:
    m = layout.count
    psi = states[:, 2]
    u, v, r = states[:, 3], states[:, 4], states[:, 5]
    torque, speed = states[:, 6:6 + m], states[:, 6 + m:]
    relative = math.radians(weather.current_towards) - psi
    relative_u = u - weather.current_speed * np.cos(relative)
    relative_v = v - weather.current_speed * np.sin(relative)
    cosine, sine = layout.directions
    x = np.asarray(layout.longitudinal)
    y = np.asarray(layout.lateral)
    axial = ((relative_u[:, None] - r[:, None] * y) * cosine
             + (relative_v[:, None] + r[:, None] * x) * sine)
    wake = np.array([1.0 - p.wake_fraction for p in layout.parameters])
    advance = axial * wake + orbital
    thrust, load = bank.loads(speed, advance, thrust_factor, torque_factor)
    per_ampere = np.array([p.torque_per_ampere for p in layout.parameters])
    emf = np.array([p.emf_per_speed for p in layout.parameters])
    resistance = np.array([p.armature_resistance for p in layout.parameters])
    current = torque / per_ampere
    voltage = emf * speed + resistance * current
    diameter = np.array([p.diameter for p in layout.parameters])
    turning = np.abs(speed) >= 0.05
    safe = np.where(turning, speed, 1.0)
    wind_force = np.column_stack(wind_load(wind_speed, weather.wind_from, psi, vessel))
    wave_force = np.column_stack(wave_drift_load(weather, envelope, psi, vessel))
    current_force = np.column_stack(current_load(relative_u, relative_v, r, vessel))
    return Response(
        time,
        states={"position": states[:, :3].copy(), "velocity": states[:, 3:6].copy(),
                "torque": torque.copy(), "speed": speed.copy()},
        inputs={"setpoint": setpoints, "wind_speed": wind_speed, "drift_envelope": envelope,
                "inflow": orbital, "thrust_factor": thrust_factor,
                "torque_factor": torque_factor},
        outputs={
            "thrust": thrust, "propeller_torque": load, "current": current, "voltage": voltage,
            "axial_speed": axial, "advance_speed": advance,
            "advance_ratio": np.asarray(np.where(turning, advance / (safe * diameter), np.nan)),
            "demand": demands, "thruster_force": thrust @ layout.effective_configuration.T,
            "wind_force": wind_force, "wave_force": wave_force, "current_force": current_force,
            "environmental_force": np.asarray(wind_force + wave_force + current_force),
        },
        parameters=VesselSetup(vessel, layout, weather),
    )
