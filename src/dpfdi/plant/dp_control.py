"""DP station keeping: PID in the body frame, thrust allocation, torque set-points.

Controller. The north/east position error is rotated into the body frame,
``e = R(psi)ᵀ·(p - p_ref)``, the heading error is wrapped to ±180°, and each
axis gets ``tau = -(K_p·e + K_d·nu + K_i·R(psi)ᵀ·∫(p - p_ref) dt)``. The gains
place each axis (mass ``M_ii`` including added mass, linear damping ``D_ii``) at
a natural period ``T_n`` and damping ratio ``zeta``: ``K_p = M·omega²``,
``K_d = 2·zeta·omega·M - D``, ``K_i = K_p·omega/10``. The integral is kept in
the NED frame so it stays attached to the weather while the heading moves, and
is clamped so its force never exceeds ``integral_limit``. The controller reads
the true position and velocity: there is no observer or wave filter, as no
first-order wave motion is simulated. With wind feed-forward the measured wind
load (same coefficients as the plant: a perfect anemometer and wind model) is
subtracted from the demand.

Allocation. The azimuths are held at fixed angles, so the thrusts solve the
linear ``B·T = tau`` (B: 3 × 4, :attr:`ThrusterLayout.effective_configuration`)
by the weighted least-squares pseudo-inverse ``T = W⁻¹·Bᵀ·(B·W⁻¹·Bᵀ)⁻¹·tau``
with ``W = diag(1/T_max²)`` (larger units take more), then each thrust is
clipped to its bollard limits ahead and astern. Clipping gives up the exact
``tau`` only in saturation, where the DP system cannot hold station anyway.

Set-points. Each thrust is turned into a torque set-point by the bollard
relation ``Q = (K_Q0/K_T0)·D·T`` with the ahead or astern coefficients by the
sign of ``T``, divided by the drive gain ``K_Y``. The difference between the
bollard relation and the real, advancing propeller is left to the integral.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError
from dpfdi.plant.hull import VesselParameters
from dpfdi.plant.layout import ThrusterLayout

__all__ = ["DPController", "DPGains", "ThrustAllocation", "clamp_integral", "control_force"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DPGains:
    """PID gains of surge, sway and yaw.

    Attributes
    ----------
    proportional : [N/m, N/m, N·m/rad]; derivative : [N·s/m, N·s/m, N·m·s/rad];
    integral : [N/(m·s), N/(m·s), N·m/(rad·s)]; integral_limit : largest integral
    force and moment [N, N, N·m].
    """

    proportional: tuple[float, float, float]
    derivative: tuple[float, float, float]
    integral: tuple[float, float, float]
    integral_limit: tuple[float, float, float]


@dataclass(frozen=True)
class DPController:
    """Settings of the DP controller: set-point, loop shape, feed-forward.

    Attributes
    ----------
    north, east : float
        Position set-point [m].
    heading : float
        Heading set-point [deg].
    natural_period : float
        Closed-loop natural period T_n of each axis [s].
    damping_ratio : float
        Closed-loop damping ratio zeta.
    wind_feedforward : bool
        Subtract the measured wind load from the demand.
    integral_limit : tuple of float
        Largest integral force and moment (X, Y, N) [N, N, N·m].

    Examples
    --------
    >>> gains = DPController().gains(VesselParameters())
    >>> round(gains.proportional[0] / 1e3)
    77
    """

    north: float = 0.0
    east: float = 0.0
    heading: float = 0.0
    natural_period: float = 60.0
    damping_ratio: float = 0.9
    wind_feedforward: bool = True
    integral_limit: tuple[float, float, float] = (1.0e6, 1.5e6, 6.0e7)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.natural_period) and self.natural_period > 0):
            raise ConfigError(f"natural_period must be positive, got {self.natural_period!r}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio > 0):
            raise ConfigError(f"damping_ratio must be positive, got {self.damping_ratio!r}")
        if len(self.integral_limit) != 3 or min(self.integral_limit) <= 0:
            raise ConfigError(f"integral_limit must be three positive numbers, got "
                              f"{self.integral_limit!r}")

    def gains(self, vessel: VesselParameters) -> DPGains:
        """PID gains that give each axis of ``vessel`` the settings' loop shape."""
        omega = 2.0 * math.pi / self.natural_period
        mass = np.diag(vessel.mass_matrix)
        damping = vessel.linear_damping
        proportional = mass * omega**2
        derivative = np.maximum(2.0 * self.damping_ratio * omega * mass - damping, 0.0)
        integral = proportional * omega / 10.0
        return DPGains(
            proportional=_triple(proportional),
            derivative=_triple(derivative),
            integral=_triple(integral),
            integral_limit=self.integral_limit,
        )


def _triple(values: FloatArray) -> tuple[float, float, float]:
    return float(values[0]), float(values[1]), float(values[2])


def control_force(
    position: tuple[float, float, float],
    velocity: tuple[float, float, float],
    integral: tuple[float, float, float],
    controller: DPController,
    gains: DPGains,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """PID force and moment demand, and the error to integrate.

    ``position`` is (north, east, psi [rad]), ``velocity`` (u, v, r) in the body
    frame, ``integral`` the time integral of the NED error (north, east, heading).
    Returns ``(tau, error)``: tau = (X, Y, N) [N, N, N·m], error in NED.

    >>> c = DPController()
    >>> tau, error = control_force((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
    ...                            c, c.gains(VesselParameters()))
    >>> round(tau[0] / 1e3), error
    (-77, (1.0, 0.0, 0.0))
    """
    north, east, psi = position
    error_north = north - controller.north
    error_east = east - controller.east
    error_heading = math.remainder(psi - math.radians(controller.heading), 2.0 * math.pi)
    cosine, sine = math.cos(psi), math.sin(psi)
    body_x = cosine * error_north + sine * error_east
    body_y = -sine * error_north + cosine * error_east
    integral_x = cosine * integral[0] + sine * integral[1]
    integral_y = -sine * integral[0] + cosine * integral[1]
    kp, kd, ki = gains.proportional, gains.derivative, gains.integral
    tau = (
        -(kp[0] * body_x + kd[0] * velocity[0] + ki[0] * integral_x),
        -(kp[1] * body_y + kd[1] * velocity[1] + ki[1] * integral_y),
        -(kp[2] * error_heading + kd[2] * velocity[2] + ki[2] * integral[2]),
    )
    return tau, (error_north, error_east, error_heading)


def clamp_integral(
    integral: tuple[float, float, float], gains: DPGains
) -> tuple[float, float, float]:
    """The integral limited so that no axis' integral force exceeds its limit.

    >>> g = DPGains((1.0,) * 3, (1.0,) * 3, (2.0, 2.0, 2.0), (10.0, 10.0, 10.0))
    >>> clamp_integral((100.0, -1.0, -100.0), g)
    (5.0, -1.0, -5.0)
    """
    limited = []
    for value, gain, limit in zip(integral, gains.integral, gains.integral_limit, strict=True):
        bound = limit / gain if gain > 0 else math.inf
        limited.append(min(max(value, -bound), bound))
    return limited[0], limited[1], limited[2]


class ThrustAllocation:
    """Weighted pseudo-inverse allocation with fixed azimuth angles and saturation.

    Parameters
    ----------
    layout
        The thrusters, their positions, angles and parameters.

    Examples
    --------
    >>> allocation = ThrustAllocation(ThrusterLayout())
    >>> thrust = allocation.allocate(np.array([100e3, 0.0, 0.0]))
    >>> [round(t / 1e3) for t in thrust]
    [0, 0, 64, 64]
    >>> [round(q / 1e3) for q in allocation.torque_setpoints(thrust)]
    [0, 0, 38, 38]
    """

    def __init__(self, layout: ThrusterLayout) -> None:
        self.layout = layout
        parameters = layout.parameters
        self.diameter = np.array([p.diameter for p in parameters])
        self.ahead_ratio = np.array([p.kq0_ahead / p.kt0_ahead for p in parameters])
        self.astern_ratio = np.array([p.kq0_astern / p.kt0_astern for p in parameters])
        self.drive_gain = np.array([p.drive_gain for p in parameters])
        torque_limit = np.array([p.torque_limit for p in parameters])
        #: Bollard thrust at the largest torque set-point, ahead and astern [N].
        self.ahead_limit = torque_limit / (self.ahead_ratio * self.diameter)
        self.astern_limit = torque_limit / (self.astern_ratio * self.diameter)
        self.astern_bound = -self.astern_limit
        # Set-point per newton of thrust, ahead and astern: (K_Q0/K_T0)·D/K_Y.
        self.ahead_factor = self.ahead_ratio * self.diameter / self.drive_gain
        self.astern_factor = self.astern_ratio * self.diameter / self.drive_gain
        configuration = layout.effective_configuration
        inverse_weight = np.diag(self.ahead_limit**2)
        normal = configuration @ inverse_weight @ configuration.T
        if np.linalg.cond(normal) > 1e12:
            raise ConfigError("thruster layout cannot produce surge, sway and yaw independently")
        #: The weighted pseudo-inverse (thrusters × 3).
        self.pseudo_inverse = inverse_weight @ configuration.T @ np.linalg.inv(normal)

    def allocate(self, force: FloatArray) -> FloatArray:
        """Thrust of each thruster [N] for the demand (X, Y, N), clipped to the limits."""
        thrust = self.pseudo_inverse @ np.asarray(force, dtype=float)
        return np.minimum(np.maximum(thrust, self.astern_bound), self.ahead_limit)

    def torque_setpoints(self, thrust: FloatArray) -> FloatArray:
        """Torque set-points SP_Q [N·m] by the bollard relation Q = K_Q/K_T·D·T."""
        factor = np.where(thrust >= 0.0, self.ahead_factor, self.astern_factor)
        return np.asarray(factor * thrust)
