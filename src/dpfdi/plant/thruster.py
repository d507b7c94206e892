"""Thruster dynamics: SCR drive, DC motor, shaft and propeller, eqs. (11)–(16), (22)–(25).

State ``x = (Q, n, v)``: torque delivered by the drive at the propeller shaft, shaft
speed and vessel surge speed; input ``u = (SP_Q, V_in)``: the torque set-point and an
advance speed no instrument measures. :func:`state_derivative` and :func:`outputs`
have python-control's signature ``f(t, x, u, params)``; they are pure, and
:mod:`dpfdi.plant.simulate` steps them with :func:`~dpfdi.plant.integrate.rk4_step`.
"""

from __future__ import annotations

import math

from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.propeller import propeller_loads

__all__ = ["armature_current", "armature_voltage", "outputs", "state_derivative"]

#: The state's, the input's and the outputs' signal names, in order.
STATES = ("torque", "speed", "surge")
INPUTS = ("setpoint", "inflow")
OUTPUTS = ("thrust", "propeller_torque", "current", "voltage")


def state_derivative(
    time: float,
    state: tuple[float, ...],
    inputs: tuple[float, float],
    parameters: ThrusterParameters,
) -> tuple[float, float, float]:
    """Time derivative of ``(Q, n, v)`` for a torque set-point ``SP_Q``.

    Drive (14): ``T_c·dQ/dt = K_Y·SP_Q - Q``.
    Shaft (15, 24): ``2·pi·I_s·dn/dt = Q - K_omega·2·pi·n - Q_p``.
    Surge (22, 25): ``m·dv/dt = -R(v) + (1 - t_T)·T_p`` (zero when held).
    The inflow ``V_in`` (:mod:`dpfdi.plant.inflow`) is added to the wake of the
    vessel's own surge. The model is time-invariant: ``time`` is not used.

    >>> p = ThrusterParameters()
    >>> dq, dn, dv = state_derivative(0.0, (0.0, 0.0, 0.0), (100e3, 0.0), p)
    >>> round(dq), dn, dv
    (200000, 0.0, 0.0)
    """
    torque, speed, surge = state
    setpoint, inflow = inputs
    p = parameters
    limited = min(max(setpoint, -p.torque_limit), p.torque_limit)
    torque_rate = (p.drive_gain * limited - torque) / p.drive_time_constant
    advance_speed = inflow + (0.0 if p.held else (1.0 - p.wake_fraction) * surge)
    thrust, load = propeller_loads(speed, advance_speed, p)
    friction = p.friction * 2.0 * math.pi * speed
    speed_rate = (torque - friction - load) / (2.0 * math.pi * p.shaft_inertia)
    if p.held:
        surge_rate = 0.0
    else:
        resistance = p.resistance_linear * surge + p.resistance_quadratic * surge * abs(surge)
        surge_rate = (-resistance + (1.0 - p.thrust_deduction) * thrust) / p.vessel_mass
    return torque_rate, speed_rate, surge_rate


def outputs(
    time: float,
    state: tuple[float, ...],
    inputs: tuple[float, float],
    parameters: ThrusterParameters,
) -> tuple[float, float, float, float]:
    """Thrust ``T_p``, propeller torque ``Q_p`` (16), current ``I_a`` (12), voltage ``V_a`` (11).

    >>> thrust, load, current, voltage = outputs(0.0, (75.2e3, 2.0, 0.0), (0.0, 0.0),
    ...                                          ThrusterParameters())
    >>> round(current), round(voltage, 1)
    (1000, 950.0)
    """
    torque, speed, surge = state
    p = parameters
    advance_speed = inputs[1] + (0.0 if p.held else (1.0 - p.wake_fraction) * surge)
    thrust, load = propeller_loads(speed, advance_speed, p)
    current = armature_current(torque, p)
    return thrust, load, current, armature_voltage(speed, current, p)


def armature_current(torque: float, parameters: ThrusterParameters) -> float:
    """Armature current from the shaft torque, eq. (12): ``Q = gear·K_TM·I_f·I_a``.

    >>> round(armature_current(75.2e3, ThrusterParameters()))
    1000
    """
    return torque / parameters.torque_per_ampere


def armature_voltage(speed: float, current: float, parameters: ThrusterParameters) -> float:
    """Armature voltage, eq. (11) plus the resistive drop: ``V_a = K_V·I_f·omega_m + R_a·I_a``.

    >>> round(armature_voltage(2.0, 4000.0, ThrusterParameters()), 1)
    965.0
    """
    return parameters.emf_per_speed * speed + parameters.armature_resistance * current
