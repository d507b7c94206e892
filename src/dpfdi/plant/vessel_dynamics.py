"""The vessel's state derivative and RK4 step, vectorised over the thrusters.

State vector: ``(north, east, psi, u, v, r, Q_1..Q_m, n_1..n_m)``. The hull is a
handful of scalars and is computed with Python floats; the thrusters are numpy
arrays of length ``m``, so one derivative costs a fixed number of numpy calls
whatever the number of thrusters. See :mod:`dpfdi.plant.vessel` for the model.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dpfdi.plant.environment import Weather, current_load
from dpfdi.plant.hull import VesselParameters
from dpfdi.plant.integrate import rk4_step
from dpfdi.plant.layout import ThrusterLayout
from dpfdi.plant.quadrants import PropellerBank

__all__ = ["VesselDynamics", "steady_speed"]

FloatArray = NDArray[np.float64]


class VesselDynamics:
    """Right-hand side of the vessel model with the inputs held over a sample.

    Parameters
    ----------
    vessel, layout, weather
        Hull, thrusters and the (constant) current of the weather.
    bank
        The thrusters' four-quadrant propellers.

    Examples
    --------
    >>> layout = ThrusterLayout()
    >>> dynamics = VesselDynamics(VesselParameters(), layout, Weather(current_speed=0.0),
    ...                           PropellerBank(layout.parameters))
    >>> dynamics.hold(np.full(4, 100e3), (0.0, 0.0, 0.0))
    >>> rate = dynamics.derivative(np.zeros(14))
    >>> [round(q) for q in rate[6:10]]
    [200000, 200000, 200000, 200000]
    """

    def __init__(
        self,
        vessel: VesselParameters,
        layout: ThrusterLayout,
        weather: Weather,
        bank: PropellerBank,
    ) -> None:
        self.vessel = vessel
        self.count = layout.count
        self.bank = bank
        parameters = layout.parameters
        # V_A = (1 - w)·((u_r - r·y)·cos a + (v_r + r·x)·sin a) = (1 - w)·Bᵀ·(u_r, v_r, r).
        wake = np.array([1.0 - p.wake_fraction for p in parameters])
        self.advance_matrix = layout.configuration.T * wake[:, None]
        self.drive_gain = np.array([p.drive_gain for p in parameters])
        self.torque_limit = np.array([p.torque_limit for p in parameters])
        self.inverse_time_constant = np.array([1.0 / p.drive_time_constant for p in parameters])
        # Shaft (24) with omega = 2·pi·n: dn/dt = (Q - K_F·2·pi·n - Q_p)/(2·pi·I_s).
        self.friction = np.array([2.0 * math.pi * p.friction for p in parameters])
        self.inverse_inertia = np.array([1.0 / (2.0 * math.pi * p.shaft_inertia)
                                         for p in parameters])
        self.configuration = layout.effective_configuration
        mass = vessel.mass_matrix
        self.inverse_surge_mass = 1.0 / float(mass[0, 0])
        sway_yaw = np.linalg.inv(mass[1:, 1:])
        self.sway_yaw_inverse = tuple(float(a) for a in sway_yaw.ravel())
        self.current_towards = math.radians(weather.current_towards)
        self.current_speed = weather.current_speed
        self.hold(np.zeros(self.count), (0.0, 0.0, 0.0))
        self.foul(np.ones(self.count), np.ones(self.count))
        #: Inflow at each propeller that does not move the hull (waves), held per sample.
        self.inflow = np.zeros(self.count)

    def hold(self, setpoint: FloatArray, environment: tuple[float, float, float]) -> None:
        """Set the inputs held over the next sample interval.

        ``setpoint`` are the torque set-points SP_Q, clipped here to the drive's
        limit; ``environment`` the wind plus wave load (X, Y, N).
        """
        limited = np.minimum(np.maximum(setpoint, -self.torque_limit), self.torque_limit)
        self.target_torque = self.drive_gain * limited
        self.environment = environment

    def foul(self, thrust_factor: FloatArray, torque_factor: FloatArray) -> None:
        """Multiply each propeller's C_T* and C_Q* by these factors from now on."""
        self.load_matrix = self.bank.load_matrix(thrust_factor, torque_factor)

    def derivative(self, state: FloatArray) -> FloatArray:
        """Time derivative of the state vector."""
        m = self.count
        _, _, psi, u, v, r = state[:6].tolist()
        torque = state[6:6 + m]
        speed = state[6 + m:]
        cosine, sine = math.cos(psi), math.sin(psi)
        relative = self.current_towards - psi
        relative_u = u - self.current_speed * math.cos(relative)
        relative_v = v - self.current_speed * math.sin(relative)
        advance = self.advance_matrix @ (relative_u, relative_v, r) + self.inflow
        thrust, load = self.bank.fast_loads(speed, advance, self.load_matrix)
        torque_rate = (self.target_torque - torque) * self.inverse_time_constant
        speed_rate = (torque - self.friction * speed - load) * self.inverse_inertia
        thrust_x, thrust_y, thrust_n = (self.configuration @ thrust).tolist()
        water_x, water_y, water_n = current_load(relative_u, relative_v, r, self.vessel)
        env_x, env_y, env_n = self.environment
        force_x = thrust_x + water_x + env_x
        force_y = thrust_y + water_y + env_y
        moment = thrust_n + water_n + env_n
        a, b, c, d = self.sway_yaw_inverse
        hull = (
            cosine * u - sine * v,
            sine * u + cosine * v,
            r,
            force_x * self.inverse_surge_mass,
            a * force_y + b * moment,
            c * force_y + d * moment,
        )
        return np.concatenate((hull, torque_rate, speed_rate))

    def rk4_step(self, state: FloatArray, h: float) -> FloatArray:
        """One step of :func:`~dpfdi.plant.integrate.rk4_step` of length ``h`` [s]."""
        return rk4_step(lambda _, x: self.derivative(x), 0.0, state, h)


def steady_speed(
    bank: PropellerBank, torque: FloatArray, advance_speed: FloatArray
) -> FloatArray:
    """Shaft speeds [rev/s] at which each shaft is in balance, eq. (24) with dn/dt = 0.

    Solves ``Q = Q_p(n, V_A) + K_F·2·pi·n`` by bisection on ±10 rev/s, vectorised
    over the propellers; ``Q_p`` rises with ``n`` at fixed ``V_A``.

    >>> bank = PropellerBank(ThrusterLayout().parameters[:2])
    >>> steady_speed(bank, np.array([100e3, -100e3]), np.zeros(2)).round(3)
    array([ 1.164, -1.198])
    """
    friction = np.array([2.0 * math.pi * p.friction for p in bank.parameters])
    low = np.full(torque.shape, -10.0)
    high = np.full(torque.shape, 10.0)
    for _ in range(60):
        middle = 0.5 * (low + high)
        _, load = bank.loads(middle, advance_speed)
        above = load + friction * middle > torque
        high = np.where(above, middle, high)
        low = np.where(above, low, middle)
    return np.asarray(0.5 * (low + high))
