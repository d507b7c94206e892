"""The vessel's state derivative, vectorised over the thrusters.

State vector: ``x = (north, east, psi, u, v, r, Q_1..Q_m, n_1..n_m)``; input
``u`` a :class:`VesselInput` held over a sample; parameters the :class:`VesselDynamics`
(the model's constant matrices). :func:`state_derivative` has python-control's
signature ``f(t, x, u, params)`` and is stepped by :func:`~dpfdi.plant.integrate.rk4_step`.
The hull is a handful of scalars and is computed with Python floats; the thrusters
are numpy arrays of length ``m``, so one derivative costs a fixed number of numpy
calls whatever the number of thrusters. See :mod:`dpfdi.plant.vessel` for the model.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from dpfdi.plant.environment import Weather, current_load
from dpfdi.plant.hull import VesselParameters
from dpfdi.plant.layout import ThrusterLayout
from dpfdi.plant.quadrants import PropellerBank

__all__ = ["VesselDynamics", "VesselInput", "state_derivative", "steady_speed"]

FloatArray = NDArray[np.float64]


class VesselInput(NamedTuple):
    """The vessel's inputs over one sample interval (:meth:`VesselDynamics.inputs`).

    Attributes
    ----------
    target_torque
        ``K_Y·SP_Q`` of each thruster, the set-point clipped to the drive's limit [N·m].
    environment
        Wind plus wave-drift load (X, Y, N) [N, N, N·m].
    inflow
        Inflow at each propeller that does not move the hull (waves) [m/s].
    load_matrix
        The propellers' four-quadrant coefficients, fouled or not
        (:meth:`~dpfdi.plant.quadrants.PropellerBank.load_matrix`).
    """

    target_torque: FloatArray
    environment: tuple[float, float, float]
    inflow: FloatArray
    load_matrix: FloatArray


class VesselDynamics:
    """The constant matrices of the vessel model: the derivative's parameters.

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
    >>> held = dynamics.inputs(np.full(4, 100e3), (0.0, 0.0, 0.0))
    >>> rate = state_derivative(0.0, np.zeros(14), held, dynamics)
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
        #: The propellers' coefficients unfouled.
        self.clean = bank.load_matrix(np.ones(self.count), np.ones(self.count))

    def inputs(
        self,
        setpoint: FloatArray,
        environment: tuple[float, float, float],
        inflow: FloatArray | None = None,
        load_matrix: FloatArray | None = None,
    ) -> VesselInput:
        """The input held over the next sample interval.

        ``setpoint`` are the torque set-points SP_Q, clipped here to the drive's
        limit; ``environment`` the wind plus wave load (X, Y, N); ``inflow`` the
        waves' inflow at each propeller (none by default); ``load_matrix`` the fouled
        coefficients (:meth:`fouled`; clean by default).
        """
        limited = np.minimum(np.maximum(setpoint, -self.torque_limit), self.torque_limit)
        return VesselInput(
            self.drive_gain * limited, environment,
            np.zeros(self.count) if inflow is None else inflow,
            self.clean if load_matrix is None else load_matrix,
        )

    def fouled(self, thrust_factor: FloatArray, torque_factor: FloatArray) -> FloatArray:
        """The coefficients with each propeller's C_T* and C_Q* multiplied by these factors."""
        return self.bank.load_matrix(thrust_factor, torque_factor)


def state_derivative(
    time: float, state: FloatArray, inputs: VesselInput, parameters: VesselDynamics
) -> FloatArray:
    """Time derivative of the vessel's state vector (time-invariant: ``time`` is not used).

    Hull ``M·nu_dot = tau``, ``eta_dot = R(psi)·nu``; drive (14) and shaft (24) of
    every thruster (:mod:`dpfdi.plant.vessel`).
    """
    model = parameters
    m = model.count
    _, _, psi, u, v, r = state[:6].tolist()
    torque = state[6:6 + m]
    speed = state[6 + m:]
    cosine, sine = math.cos(psi), math.sin(psi)
    relative = model.current_towards - psi
    relative_u = u - model.current_speed * math.cos(relative)
    relative_v = v - model.current_speed * math.sin(relative)
    advance = model.advance_matrix @ (relative_u, relative_v, r) + inputs.inflow
    thrust, load = model.bank.fast_loads(speed, advance, inputs.load_matrix)
    torque_rate = (inputs.target_torque - torque) * model.inverse_time_constant
    speed_rate = (torque - model.friction * speed - load) * model.inverse_inertia
    thrust_x, thrust_y, thrust_n = (model.configuration @ thrust).tolist()
    water_x, water_y, water_n = current_load(relative_u, relative_v, r, model.vessel)
    env_x, env_y, env_n = inputs.environment
    force_x = thrust_x + water_x + env_x
    force_y = thrust_y + water_y + env_y
    moment = thrust_n + water_n + env_n
    a, b, c, d = model.sway_yaw_inverse
    hull = (
        cosine * u - sine * v,
        sine * u + cosine * v,
        r,
        force_x * model.inverse_surge_mass,
        a * force_y + b * moment,
        c * force_y + d * moment,
    )
    return np.concatenate((hull, torque_rate, speed_rate))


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
