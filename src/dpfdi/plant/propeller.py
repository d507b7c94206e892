"""Open-water propeller characteristics, eqs. (16)–(21) of the paper.

Thrust and torque are ``T_p = K_T·rho·D⁴·n·|n|`` and ``Q_p = K_Q·rho·D⁵·n·|n|``
with ``K_T`` and ``K_Q`` linear in the advance ratio ``J = V_A/(n·D)``. Reverse
rotation uses the astern coefficients, so the sign of thrust and torque follows
the sign of ``n``.
"""

from __future__ import annotations

import math

from dpfdi.plant.parameters import ThrusterParameters

__all__ = ["advance_ratio", "open_water_coefficients", "propeller_loads"]

#: Speed magnitude [rev/s] below which J is evaluated at this speed, to stay finite.
MINIMUM_SPEED_FOR_ADVANCE = 0.05

#: Advance ratios outside this range are clipped; the linear curves are not valid beyond.
ADVANCE_RATIO_RANGE = (-0.6, 0.9)


def advance_ratio(advance_speed: float, speed: float, diameter: float) -> float:
    """Advance ratio ``J = V_A/(n·D)``, signed, clipped to the curves' range.

    A positive J means the inflow comes from the direction the propeller pushes
    water from (ahead rotation and ahead inflow, or astern and astern).

    >>> advance_ratio(1.0, 2.0, 4.0)
    0.125
    >>> advance_ratio(1.0, -2.0, 4.0)
    -0.125
    """
    magnitude = max(abs(speed), MINIMUM_SPEED_FOR_ADVANCE)
    j = advance_speed / (math.copysign(magnitude, speed if speed != 0 else 1.0) * diameter)
    low, high = ADVANCE_RATIO_RANGE
    return min(max(j, low), high)


def open_water_coefficients(
    advance: float, speed: float, parameters: ThrusterParameters
) -> tuple[float, float]:
    """Thrust and torque coefficients ``(K_T, K_Q)`` at advance ratio ``J``.

    >>> p = ThrusterParameters()
    >>> open_water_coefficients(0.0, 1.0, p)
    (0.445, 0.0666)
    >>> open_water_coefficients(0.0, -1.0, p)
    (0.347, 0.0628)
    """
    if speed >= 0.0:
        kt0, kq0 = parameters.kt0_ahead, parameters.kq0_ahead
    else:
        kt0, kq0 = parameters.kt0_astern, parameters.kq0_astern
    kt = kt0 * (1.0 + parameters.kt_slope * advance)
    kq = kq0 * (1.0 + parameters.kq_slope * advance)
    return kt, kq


def propeller_loads(
    speed: float, advance_speed: float, parameters: ThrusterParameters
) -> tuple[float, float]:
    """Propeller thrust and torque ``(T_p, Q_p)`` [N, N·m] at shaft speed ``n`` [rev/s].

    >>> p = ThrusterParameters()
    >>> thrust, torque = propeller_loads(2.0, 0.0, p)
    >>> round(thrust / 1e3), round(torque / 1e3)
    (467, 280)
    >>> thrust, torque = propeller_loads(-2.0, 0.0, p)
    >>> thrust < 0 and torque < 0
    True
    """
    d = parameters.diameter
    rho = parameters.water_density
    j = advance_ratio(advance_speed, speed, d)
    kt, kq = open_water_coefficients(j, speed, parameters)
    n_abs_n = speed * abs(speed)
    return kt * rho * d**4 * n_abs_n, kq * rho * d**5 * n_abs_n
