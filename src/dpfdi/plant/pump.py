"""A motor-driven centrifugal pump, the plant of ``pump.toml``.

The shaft power follows exactly the structure of the configuration's model functions::

    shaft   = q·p·(a0 + b0·T) + c0·q           (hydraulic side; 1/efficiency = a0 + b0·T)
    u·i     = shaft + r0·i²                    (electrical side; copper loss r0·i²)

with q the flow, p the pressure rise, T the fluid temperature, u and i the motor's
voltage and current. The efficiency rises with temperature (a less viscous fluid has
less friction loss) by about 0.5 %/°C, so a temperature sensor error shows in the
power balance. The drive is an equivalent DC machine (torque ∝ current, back-EMF ∝
speed) and the rotor inertia is neglected, so the balance holds at every sample.
The pump follows the affinity laws: flow ∝ speed, pressure ∝ speed² less a droop ∝ q².
:mod:`dpfdi.sensors.pump` reads it with the pump's instruments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["PumpParameters", "PumpProfile", "PumpRun", "simulate_pump"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PumpParameters:
    """Physical constants of a 150 kW pump set (SI; °C).

    Attributes
    ----------
    rated_speed : shaft speed at 100 % [rad/s] (1500 rpm).
    rated_flow : flow at 100 % speed and 100 % flow set-point [m³/s].
    shutoff_pressure : pressure rise at rated speed and zero flow [Pa].
    pressure_droop : fall of the pressure rise with the flow squared [Pa/(m³/s)²].
    hydraulic_coefficient : a0, shaft power per hydraulic power at 0 °C.
    temperature_coefficient : b0, its change per °C (negative: warmer is more efficient).
    flow_loss : c0, flow-proportional loss (leakage, disc friction) [W/(m³/s)].
    torque_constant : torque per ampere, also back-EMF per rad/s [N·m/A = V·s/rad].
    resistance : r0, the motor's equivalent resistance [Ω].
    speed_time_constant, flow_time_constant : first-order lags of the drive and valve [s].
    """

    rated_speed: float = 50.0 * np.pi
    rated_flow: float = 0.25
    shutoff_pressure: float = 6.0e5
    pressure_droop: float = 2.4e6
    hydraulic_coefficient: float = 1.5
    temperature_coefficient: float = -0.006
    flow_loss: float = 2.5e4
    torque_constant: float = 4.0
    resistance: float = 0.05
    speed_time_constant: float = 2.0
    flow_time_constant: float = 4.0

    @property
    def true_parameters(self) -> dict[str, float]:
        """The values identification should find, by parameter name.

        >>> PumpParameters().true_parameters["hydraulic.b"]
        -0.006
        """
        return {
            "electrical.r": self.resistance,
            "hydraulic.a": self.hydraulic_coefficient,
            "hydraulic.b": self.temperature_coefficient,
            "hydraulic.c": self.flow_loss,
        }


@dataclass(frozen=True)
class PumpProfile:
    """Stepped speed and flow set-points, a slow temperature.

    Speed levels are fractions of the rated speed, flow levels fractions of the flow
    the affinity laws give at that speed. The two cycle with different dwell times so
    that the operating point visits many combinations. The temperature follows
    ``mid - half·cos(2π·t/period)``, from ``temperature_low`` at t = 0 up to
    ``temperature_high`` at half a period.

    >>> profile = PumpProfile()
    >>> speed, flow, temperature = profile.setpoints(np.array([0.0, 600.0]))
    >>> speed.tolist(), flow.tolist(), temperature.round(6).tolist()
    ([0.7, 0.85], [0.6, 1.15], [20.0, 60.0])
    """

    speed_levels: Sequence[float] = (0.7, 0.9, 1.0, 0.8, 0.6, 0.95, 0.75, 0.85)
    flow_levels: Sequence[float] = (0.6, 1.0, 0.8, 1.15, 0.45, 0.9, 0.7)
    speed_dwell: float = 40.0
    flow_dwell: float = 25.0
    temperature_low: float = 20.0
    temperature_high: float = 60.0
    temperature_period: float = 1200.0

    def setpoints(self, times: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Speed and flow set-points (fractions) and temperature [°C]."""
        t = np.asarray(times, dtype=float)
        speed_index = np.floor(t / self.speed_dwell).astype(int) % len(self.speed_levels)
        flow_index = np.floor(t / self.flow_dwell).astype(int) % len(self.flow_levels)
        middle = (self.temperature_low + self.temperature_high) / 2.0
        half = (self.temperature_high - self.temperature_low) / 2.0
        temperature = middle - half * np.cos(2.0 * np.pi * t / self.temperature_period)
        speed = np.asarray(self.speed_levels, dtype=float)[speed_index]
        flow = np.asarray(self.flow_levels, dtype=float)[flow_index]
        return speed, flow, temperature


@dataclass(frozen=True)
class PumpRun:
    """True (noise-free) pump signals at the sample times.

    Attributes
    ----------
    time : s; speed : rad/s; flow : m³/s; pressure : Pa (rise across the pump);
    temperature : °C; shaft_power : W; current : A; voltage : V.
    """

    time: FloatArray
    speed: FloatArray
    flow: FloatArray
    pressure: FloatArray
    temperature: FloatArray
    shaft_power: FloatArray
    current: FloatArray
    voltage: FloatArray
    parameters: PumpParameters


def _lag(setpoint: FloatArray, time_constant: float, sample_rate: float) -> FloatArray:
    """First-order lag of a set-point held over each sample."""
    gain = 1.0 - np.exp(-1.0 / (time_constant * sample_rate))
    output = np.empty_like(setpoint)
    state = float(setpoint[0])
    for k, target in enumerate(setpoint):
        output[k] = state
        state += gain * (float(target) - state)
    return output


def simulate_pump(
    duration: float,
    profile: PumpProfile | None = None,
    parameters: PumpParameters | None = None,
    *,
    sample_rate: float = 10.0,
) -> PumpRun:
    """Simulate the pump following ``profile`` for ``duration`` seconds.

    >>> run = simulate_pump(60.0)
    >>> p = run.parameters
    >>> electrical = run.voltage * run.current - p.resistance * run.current**2
    >>> bool(np.allclose(electrical, run.shaft_power))
    True
    >>> round(float(run.shaft_power.max()) / 1e3)  # kW
    118
    """
    p = parameters or PumpParameters()
    chosen = profile or PumpProfile()
    if duration <= 0 or sample_rate <= 0:
        raise ValueError("duration and sample_rate must be positive")
    time = np.arange(int(round(duration * sample_rate))) / sample_rate
    speed_setpoint, flow_setpoint, temperature = chosen.setpoints(time)
    speed_fraction = _lag(speed_setpoint, p.speed_time_constant, sample_rate)
    flow_fraction = _lag(flow_setpoint, p.flow_time_constant, sample_rate)
    speed = speed_fraction * p.rated_speed
    flow = flow_fraction * speed_fraction * p.rated_flow
    pressure = speed_fraction**2 * p.shutoff_pressure - p.pressure_droop * flow**2
    ratio = p.hydraulic_coefficient + p.temperature_coefficient * temperature
    shaft_power = flow * pressure * ratio + p.flow_loss * flow
    current = shaft_power / speed / p.torque_constant
    voltage = p.torque_constant * speed + p.resistance * current
    return PumpRun(time, speed, flow, pressure, temperature, shaft_power, current, voltage, p)
