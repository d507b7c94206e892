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

from dpfdi.checks import positive
from dpfdi.plant.response import Response

__all__ = ["PumpParameters", "PumpProfile", "outputs", "simulate_pump", "state_derivative"]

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


def state_derivative(
    time: float,
    state: tuple[float, float],
    inputs: tuple[float, float, float],
    parameters: PumpParameters,
) -> tuple[float, float]:
    """Time derivative of the drive's and the valve's first-order lags.

    State ``x = (speed fraction, flow fraction)``, input ``u = (speed set-point,
    flow set-point, temperature)``: ``T_s·dx_0/dt = u_0 - x_0``, ``T_f·dx_1/dt = u_1 - x_1``.

    >>> [round(rate, 6) for rate in state_derivative(0.0, (0.5, 1.0), (0.7, 0.6, 20.0),
    ...                                              PumpParameters())]
    [0.1, -0.1]
    """
    p = parameters
    return ((inputs[0] - state[0]) / p.speed_time_constant,
            (inputs[1] - state[1]) / p.flow_time_constant)


def outputs(
    time: FloatArray | float,
    state: tuple[FloatArray, FloatArray],
    inputs: tuple[FloatArray, FloatArray, FloatArray],
    parameters: PumpParameters,
) -> tuple[FloatArray, ...]:
    """Speed, flow, pressure rise, shaft power, current and voltage (one or many samples).

    The affinity laws, the power balance of the module's docstring and the DC drive:
    ``q = x_1·x_0·q_rated``, ``p = x_0²·p_shutoff - droop·q²``,
    ``shaft = q·p·(a0 + b0·T) + c0·q``, ``i = shaft/(omega·K)``, ``u = K·omega + r0·i``.
    """
    p = parameters
    speed_fraction, flow_fraction = state
    temperature = inputs[2]
    speed = speed_fraction * p.rated_speed
    flow = flow_fraction * speed_fraction * p.rated_flow
    pressure = speed_fraction**2 * p.shutoff_pressure - p.pressure_droop * flow**2
    ratio = p.hydraulic_coefficient + p.temperature_coefficient * temperature
    shaft_power = flow * pressure * ratio + p.flow_loss * flow
    current = shaft_power / speed / p.torque_constant
    voltage = p.torque_constant * speed + p.resistance * current
    return speed, flow, pressure, shaft_power, current, voltage


#: The state's, the input's and the outputs' signal names, in order.
STATES = ("speed_fraction", "flow_fraction")
INPUTS = ("speed_setpoint", "flow_setpoint", "temperature")
OUTPUTS = ("speed", "flow", "pressure", "shaft_power", "current", "voltage")


def _lag(setpoint: FloatArray, time_constant: float, sample_rate: float) -> FloatArray:
    """A first-order lag of :func:`state_derivative`, the set-point held over each sample.

    Its exact solution over a sample, ``x + (1 - e^(-h/T))·(u - x)``, to which any
    integrator of the derivative converges (the lag is linear); it starts in balance.
    """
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
) -> Response[PumpParameters]:
    """Simulate the pump following ``profile`` for ``duration`` seconds.

    The response has the states ``speed_fraction`` and ``flow_fraction``, the inputs
    ``speed_setpoint``, ``flow_setpoint`` and ``temperature`` [°C], and the outputs
    ``speed`` [rad/s], ``flow`` [m³/s], ``pressure`` [Pa] (rise across the pump),
    ``shaft_power`` [W], ``current`` [A] and ``voltage`` [V].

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
    positive("simulate_pump", "duration", duration)
    positive("simulate_pump", "sample_rate", sample_rate)
    time = np.arange(int(round(duration * sample_rate))) / sample_rate
    inputs = chosen.setpoints(time)
    state = (_lag(inputs[0], p.speed_time_constant, sample_rate),
             _lag(inputs[1], p.flow_time_constant, sample_rate))
    return Response(
        time,
        states=dict(zip(STATES, state, strict=True)),
        inputs=dict(zip(INPUTS, inputs, strict=True)),
        outputs=dict(zip(OUTPUTS, outputs(time, state, inputs, p), strict=True)),
        parameters=p,
    )
