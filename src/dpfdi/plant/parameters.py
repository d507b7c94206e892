"""Physical parameters of one DP thruster: SCR drive, DC motor, shaft, propeller, vessel.

All values are SI. Speeds ``n`` are in revolutions per second of the propeller
shaft, torques in N·m at the propeller shaft. The defaults describe a 4 MW,
4 m fixed-pitch thruster of an offshore supply vessel (see ``docs/equations.md``
for the sources of each number).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ThrusterParameters"]


@dataclass(frozen=True)
class ThrusterParameters:
    """Parameters of the thruster plant, with defaults for a realistic DP thruster.

    Attributes
    ----------
    diameter : float
        Propeller diameter D [m].
    water_density : float
        Sea-water density rho [kg/m³].
    kt0_ahead, kq0_ahead : float
        Open-water thrust and torque coefficients at J = 0, ahead rotation.
    kt0_astern, kq0_astern : float
        The same for astern (reverse) rotation.
    kt_slope, kq_slope : float
        Relative slopes (dK/dJ)/K0 of the linear open-water curves: the
        reference curves fall from K_T = 0.4566, K_Q = 0.0700 at J = 0 to 0.1798,
        0.0312 at J = 0.6632.
    shaft_inertia : float
        Inertia of shaft, gear, motor and entrained water referred to the
        propeller shaft I_s [kg·m²].
    friction : float
        Viscous shaft friction K_omega, Q_f = K_omega·omega [N·m·s/rad].
    gear_ratio : float
        Motor speed / propeller speed.
    flux_constant : float
        DC-motor constant K_V·I_f with constant field: back-EMF per motor rad/s
        and torque per armature ampere [V·s/rad = N·m/A].
    armature_resistance : float
        Armature-circuit resistance R_a [ohm].
    drive_gain : float
        Static gain K_Y of the SCR drive torque loop, eq. (14).
    drive_time_constant : float
        Time constant T_c of the torque loop, eq. (14) [s].
    rated_torque : float
        Propeller-shaft torque at the motor's rating (78 kN·m × gear × 0.95) [N·m].
    torque_limit : float
        Largest torque set-point magnitude accepted by the drive [N·m].
    vessel_mass : float
        Vessel mass including surge added mass [kg].
    resistance_linear, resistance_quadratic : float
        Surge resistance R(v) = X_u·v + X_uu·v·|v| [N·s/m], [N·s²/m²].
    thrust_deduction : float
        Thrust-deduction factor t_T.
    wake_fraction : float
        Wake fraction w, V_A = (1 - w)·v.
    held : bool
        When true (the default) the vessel is held at zero speed: a quay or
        bollard trial, or DP station keeping with the other thrusters cancelling
        this one's thrust, so V_A = 0 and J = 0. When false the surge equation
        (22, 25) is integrated with this thruster alone and J follows the vessel.

    Examples
    --------
    >>> p = ThrusterParameters()
    >>> round(p.rated_speed, 2)
    2.06
    >>> round(p.rated_current)
    3936
    """

    diameter: float = 4.0
    water_density: float = 1025.0
    kt0_ahead: float = 0.445
    kq0_ahead: float = 0.0666
    kt0_astern: float = 0.347
    kq0_astern: float = 0.0628
    kt_slope: float = -0.9141
    kq_slope: float = -0.8358
    shaft_inertia: float = 25_000.0
    friction: float = 720.0
    gear_ratio: float = 4.0
    flux_constant: float = 18.8
    armature_resistance: float = 0.005
    drive_gain: float = 1.0
    drive_time_constant: float = 0.5
    rated_torque: float = 296_000.0
    torque_limit: float = 320_000.0
    vessel_mass: float = 6.0e6
    resistance_linear: float = 2.0e4
    resistance_quadratic: float = 1.8e5
    thrust_deduction: float = 0.1
    wake_fraction: float = 0.1
    held: bool = True

    @property
    def rated_speed(self) -> float:
        """Propeller speed at which the open-water torque equals the rated torque [rev/s]."""
        rho_d5 = self.water_density * self.diameter**5
        return math.sqrt(self.rated_torque / (self.kq0_ahead * rho_d5))

    @property
    def rated_current(self) -> float:
        """Armature current at the rated torque [A]."""
        return self.rated_torque / (self.gear_ratio * self.flux_constant)

    @property
    def emf_per_speed(self) -> float:
        """Back-EMF per propeller rev/s, 2·pi·gear·K_V·I_f [V·s]."""
        return 2.0 * math.pi * self.gear_ratio * self.flux_constant

    @property
    def torque_per_ampere(self) -> float:
        """Propeller-shaft torque per armature ampere, gear·K_TM·I_f [N·m/A]."""
        return self.gear_ratio * self.flux_constant
