"""Fixed-step RK4 simulation of the thruster plant.

The set-point is held constant over each sample interval (the DP controller
writes it at the sample rate); the plant is integrated with several RK4 steps
per sample and its true outputs are returned at the sample times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.plant.inflow import Inflow
from dpfdi.plant.integrate import rk4_step
from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.profiles import Profile
from dpfdi.plant.propeller import propeller_loads
from dpfdi.plant.thruster import armature_current, armature_voltage, state_derivative

__all__ = ["PlantRun", "simulate"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlantRun:
    """True (noise-free) plant signals at the sample times.

    Attributes
    ----------
    time : seconds; setpoint : SP_Q [N·m]; torque : Q [N·m]; speed : n [rev/s];
    surge : v [m/s]; thrust : T_p [N]; propeller_torque : Q_p [N·m];
    current : I_a [A]; voltage : V_a [V]; inflow : the unmeasured advance speed
    added at the propeller [m/s] (zeros without one).
    """

    time: FloatArray
    setpoint: FloatArray
    torque: FloatArray
    speed: FloatArray
    surge: FloatArray
    thrust: FloatArray
    propeller_torque: FloatArray
    current: FloatArray
    voltage: FloatArray
    parameters: ThrusterParameters
    inflow: FloatArray | None = None

    @property
    def sample_rate(self) -> float:
        """Samples per second."""
        return float(1.0 / (self.time[1] - self.time[0]))


def simulate(
    profile: Profile,
    duration: float,
    parameters: ThrusterParameters | None = None,
    *,
    sample_rate: float = 10.0,
    steps_per_sample: int = 5,
    inflow: Inflow | None = None,
) -> PlantRun:
    """Simulate the thruster following ``profile`` for ``duration`` seconds.

    Starts at rest. Returns :class:`PlantRun` sampled at ``sample_rate`` Hz.
    ``inflow`` adds an unmeasured advance speed at the propeller, interpolated
    linearly within each sample interval.

    >>> from dpfdi.plant.profiles import StepTest
    >>> run = simulate(StepTest(levels=(0.5,), dwell=60.0), 30.0)
    >>> len(run.time), round(float(run.speed[-1]), 2)
    (300, 1.42)
    """
    p = parameters or ThrusterParameters()
    if duration <= 0 or sample_rate <= 0:
        raise ValueError("duration and sample_rate must be positive")
    count = int(round(duration * sample_rate))
    time = np.arange(count) / sample_rate
    setpoint = profile.setpoint(time, p.rated_torque)
    h = 1.0 / (sample_rate * steps_per_sample)
    fine = np.arange(count * steps_per_sample * 2 + 1, dtype=float) * (h / 2.0)
    advance = (inflow or Inflow()).advance_speed(fine)
    states = np.empty((count, 3))
    state = (0.0, 0.0, 0.0)
    for i in range(count):
        states[i] = state
        sp = float(setpoint[i])
        for k in range(steps_per_sample):
            at = 2 * (i * steps_per_sample + k)
            state = _rk4_step(state, sp, h, p, advance[at : at + 3])
    torque, speed, surge = states.T
    sampled = advance[:: 2 * steps_per_sample][:count]
    loads = np.array(
        [propeller_loads(n, a + (0.0 if p.held else (1 - p.wake_fraction) * v), p)
         for n, v, a in zip(speed, surge, sampled, strict=True)]
    ).reshape(-1, 2)
    current = np.array([armature_current(q, p) for q in torque])
    voltage = np.array(
        [armature_voltage(n, i, p) for n, i in zip(speed, current, strict=True)]
    )
    return PlantRun(
        time=time, setpoint=setpoint, torque=torque, speed=speed, surge=surge,
        thrust=loads[:, 0], propeller_torque=loads[:, 1], current=current,
        voltage=voltage, parameters=p,
        inflow=sampled if inflow is not None and inflow.active else None,
    )


def _rk4_step(
    state: tuple[float, float, float], setpoint: float, h: float, p: ThrusterParameters,
    inflow: FloatArray,
) -> tuple[float, float, float]:
    """One step of :func:`~dpfdi.plant.integrate.rk4_step`; ``inflow`` holds V_A at the
    step's start, middle and end."""
    start, middle, end = (float(a) for a in inflow)

    def derivative(t: float, x: tuple[float, ...]) -> tuple[float, ...]:
        advance = start if t == 0.0 else end if t == h else middle
        return state_derivative(x, setpoint, p, advance)  # type: ignore[arg-type]

    return rk4_step(derivative, 0.0, state, h)  # type: ignore[return-value]
