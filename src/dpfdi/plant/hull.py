"""Hull of the DP vessel: mass, added mass, damping and load coefficients (3 DOF).

The defaults describe an offshore supply vessel like Fossen's OSV
(cybergalactic/MSS ``osv.m``: L = 83 m, B = 18 m, two bow tunnel thrusters and
two stern azimuths) at 6000 t. The origin is midships on the centre line and is
taken as the centre of gravity (``osv.m`` puts it 4.5 m aft), so the rigid-body
mass matrix is diagonal; the added masses are the zero-frequency values of
``osv.m``. Coriolis and centripetal terms are left out: at DP speeds
(u, v < 1 m/s, r < 0.01 rad/s) they are below 1 kN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError

__all__ = ["VesselParameters"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class VesselParameters:
    """Parameters of the vessel's horizontal-plane model (surge, sway, yaw).

    Attributes
    ----------
    length, beam, draught : float
        Hull dimensions L, B, T [m] (T = 6 m and C_b = 0.65 give 6000 t).
    mass : float
        Displacement mass m [kg].
    yaw_gyration_radius : float
        Radius of gyration in yaw, 0.25·L as in ``osv.m`` [m].
    added_mass_surge, added_mass_sway, added_mass_yaw, added_mass_sway_yaw : float
        Zero-frequency added masses -X_u̇, -Y_v̇, -N_ṙ, -Y_ṙ of ``osv.m``
        [kg, kg, kg·m², kg·m].
    surge_time_constant, sway_time_constant, yaw_time_constant : float
        Linear damping D_ii = M_ii/T_i on the velocity relative to the water [s].
        ``osv.m`` uses 100, 100 and 1 s; the yaw value here is 50 s because the
        quadratic cross-flow drag, not an artificial linear term, should dominate
        yaw damping at DP speeds.
    surge_drag_coefficient : float
        Quadratic surge drag X = -½·rho·B·T·C_x·u_r·|u_r|; 0.3 gives
        X_uu ≈ 17 kN·s²/m², close to ``osv.m``'s value (full thrust at 7.7 m/s).
    crossflow_drag_coefficient : float
        Cross-flow drag coefficient C_y of the hull sections (Hoerner, 0.6–1.0),
        used for sway, Y = -½·rho·L·T·C_y·v_r·|v_r|, and yaw,
        N = -½·rho·T·C_y·(L⁴/32)·r·|r|.
    water_density, air_density : float
        rho and rho_a [kg/m³].
    frontal_wind_area, lateral_wind_area : float
        Projected areas above the water A_F, A_L [m²].
    wind_surge_coefficient, wind_sway_coefficient, wind_yaw_coefficient : float
        c_x, c_y, c_n of the wind coefficients C_X = -c_x·cos(gamma),
        C_Y = -c_y·sin(gamma), C_N = -c_n·sin(2·gamma) (Fossen 2021, §10.1:
        c_x 0.50–0.90, c_y 0.70–0.95, c_n 0.05–0.20).
    drift_surge_coefficient, drift_sway_coefficient, drift_yaw_coefficient : float
        Mean wave-drift coefficients, as fractions of the drift force on a fully
        reflecting wall of the same length (see :mod:`dpfdi.plant.environment`).

    Examples
    --------
    >>> v = VesselParameters()
    >>> v.mass_matrix.round(-5)[0, 0]
    np.float64(7000000.0)
    >>> round(v.linear_damping[1])
    90000
    """

    length: float = 83.0
    beam: float = 18.0
    draught: float = 6.0
    mass: float = 6.0e6
    yaw_gyration_radius: float = 20.75
    added_mass_surge: float = 1.0e6
    added_mass_sway: float = 3.0e6
    added_mass_yaw: float = 1.156e9
    added_mass_sway_yaw: float = -6.0e6
    surge_time_constant: float = 100.0
    sway_time_constant: float = 100.0
    yaw_time_constant: float = 50.0
    surge_drag_coefficient: float = 0.3
    crossflow_drag_coefficient: float = 0.8
    water_density: float = 1025.0
    air_density: float = 1.226
    frontal_wind_area: float = 250.0
    lateral_wind_area: float = 800.0
    wind_surge_coefficient: float = 0.7
    wind_sway_coefficient: float = 0.85
    wind_yaw_coefficient: float = 0.1
    drift_surge_coefficient: float = 0.3
    drift_sway_coefficient: float = 0.2
    drift_yaw_coefficient: float = 0.01

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if field.name == "added_mass_sway_yaw":
                if not math.isfinite(value):
                    raise ConfigError(f"{field.name} must be finite, got {value!r}")
            elif not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{field.name} must be positive, got {value!r}")

    @property
    def yaw_inertia(self) -> float:
        """Rigid-body moment of inertia in yaw I_z = m·R66² [kg·m²]."""
        return self.mass * self.yaw_gyration_radius**2

    @property
    def mass_matrix(self) -> FloatArray:
        """M = M_RB + M_A in surge, sway, yaw."""
        return np.array([
            [self.mass + self.added_mass_surge, 0.0, 0.0],
            [0.0, self.mass + self.added_mass_sway, self.added_mass_sway_yaw],
            [0.0, self.added_mass_sway_yaw, self.yaw_inertia + self.added_mass_yaw],
        ])

    @property
    def linear_damping(self) -> FloatArray:
        """Diagonal of the linear damping matrix D [N·s/m, N·s/m, N·m·s]."""
        diagonal = np.diag(self.mass_matrix)
        constants = np.array(
            [self.surge_time_constant, self.sway_time_constant, self.yaw_time_constant]
        )
        return np.asarray(diagonal / constants)

    @property
    def quadratic_damping(self) -> tuple[float, float, float]:
        """Quadratic drag coefficients X_uu, Y_vv, N_rr (positive) of the relative flow."""
        half_rho = 0.5 * self.water_density
        surge = half_rho * self.beam * self.draught * self.surge_drag_coefficient
        sway = half_rho * self.length * self.draught * self.crossflow_drag_coefficient
        yaw = half_rho * self.draught * self.crossflow_drag_coefficient * self.length**4 / 32.0
        return surge, sway, yaw

    @property
    def munk_coefficient(self) -> float:
        """Coefficient M_A22 - M_A11 of the Munk moment N = -(M_A22 - M_A11)·u_r·v_r [kg]."""
        return self.added_mass_sway - self.added_mass_surge

    @cached_property
    def drag_coefficients(self) -> tuple[float, ...]:
        """Linear D_11, D_22, D_66, quadratic X_uu, Y_vv, N_rr and Munk coefficients.

        Computed once per parameter set: the simulation reads them at every step.
        """
        linear = tuple(float(d) for d in self.linear_damping)
        return (*linear, *self.quadratic_damping, self.munk_coefficient)
