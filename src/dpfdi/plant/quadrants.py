"""Four-quadrant open-water propeller characteristics, eqs. (17)–(21) of the paper.

The loads are written on the relative speed at 0.7 R instead of ``n·D``, so they
stay finite through ``n = 0`` and cover the four quadrants (ahead or astern
rotation × inflow from ahead or astern)::

    beta  = atan2(V_A, 0.7·pi·n·D)                           (20)
    V_r²  = V_A² + (0.7·pi·n·D)²                              (19)
    T     = ½·rho·C_T*(beta)·V_r²·pi·D²/4                     (17)
    Q     = ½·rho·C_Q*(beta)·V_r²·pi·D³/4                     (18)
    C*(beta) = sum_k A_k·cos(k·beta) + B_k·sin(k·beta),  k = 0..5

Quadrants: 1st ``0 <= beta <= 90°`` (ahead, inflow from ahead), 2nd ``90..180°``
(astern rotation, inflow from ahead), 3rd ``-180..-90°`` (astern, inflow from
astern), 4th ``-90..0°`` (ahead, inflow from astern). ``J = 0.7·pi·tan(beta)``
in the 1st and 3rd quadrants, and ``C* = 8·K·cos²(beta)/(0.49·pi³)`` wherever
the open-water ``K(J)`` applies.

The Fourier coefficients are a constrained least-squares fit made from the
:class:`~dpfdi.plant.parameters.ThrusterParameters`, so they follow any
parameter set:

* exactly (equality constraints) ``K_T = kt0_ahead``, ``K_Q = kq0_ahead`` at
  ``beta = 0`` and ``-kt0_astern``, ``-kq0_astern`` at ``beta = 180°``;
* weight 1: the linear curves ``K = K0·(1 + slope·J)`` of ahead rotation for
  ``J`` from -0.3 to 0.6632 (the range of the reference data, extended a little
  into the 4th quadrant);
* weight 0.5: the same linear curves with the astern ``K0`` for astern rotation
  (``J`` from -0.3 to 0.6632, seen from the propeller), near ``beta = ±180°``;
* weight 2: the locked propeller (``n = 0``) with ``C_T* = ∓0.8`` and
  ``C_Q* = ∓0.11`` at ``beta = ±90°`` (a drag pushing the propeller downstream
  and a windmilling torque). These two values are assumed, round numbers of the
  order of published Wageningen four-quadrant data; they are not in the
  project's reference;
* a smoothness penalty: one extra row ``1e-3·k²·A_k = 0`` (and ``B_k``) per
  coefficient, so the series does not oscillate between the fitted arcs.

With the default parameters the fit follows the linear ``K_T(J)``, ``K_Q(J)``
over ``0 <= J <= 0.6632`` within 0.00015 in K_T (0.03 % of K_T0) and 0.00002 in
K_Q (0.03 % of K_Q0); see :func:`linear_curve_error`.

>>> curves = fit_four_quadrant(ThrusterParameters())
>>> [round(a, 4) for a in curves.thrust_cosine]
[0.0127, 0.2074, 0.0129, -0.0115, 0.0002, 0.0127]
>>> [round(b, 4) for b in curves.thrust_sine]
[0.0, -0.6324, -0.0242, 0.1314, -0.0009, -0.0362]
>>> [round(a, 4) for a in curves.torque_cosine]
[0.0005, 0.0333, 0.0005, -0.001, 0.0, 0.0018]
>>> [round(b, 4) for b in curves.torque_sine]
[0.0, -0.0886, -0.0007, 0.0166, -0.0001, -0.0048]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dpfdi.plant.parameters import ThrusterParameters

__all__ = [
    "FourQuadrantCurves",
    "PropellerBank",
    "fit_four_quadrant",
    "four_quadrant_loads",
    "linear_curve_error",
    "pitch_angle",
]

FloatArray = NDArray[np.float64]

#: Number of harmonics of the Fourier series.
SERIES_ORDER = 5

#: Assumed ``|C_T*|`` and ``|C_Q*|`` of the locked propeller (beta = ±90°).
LOCKED_THRUST_COEFFICIENT = 0.8
LOCKED_TORQUE_COEFFICIENT = 0.11

#: Advance ratios of the linear open-water curves used in the fit.
FIT_ADVANCE_RANGE = (-0.3, 0.6632)

#: C* = COEFFICIENT_SCALE·K at J = 0: 8/(0.49·pi³).
COEFFICIENT_SCALE = 8.0 / (0.49 * math.pi**3)

_SMOOTHNESS = 1e-3


def pitch_angle(advance_speed: ArrayLike, speed: ArrayLike, diameter: ArrayLike) -> FloatArray:
    """Hydrodynamic pitch angle ``beta = atan2(V_A, 0.7·pi·n·D)`` [rad], eq. (20).

    >>> [round(math.degrees(float(b))) for b in pitch_angle([0.0, 0.0, 1.0], [1.0, -1.0, 0.0], 4.0)]
    [0, 180, 90]
    """
    tangential = 0.7 * math.pi * np.asarray(speed, dtype=float) * np.asarray(diameter, dtype=float)
    return np.arctan2(np.asarray(advance_speed, dtype=float), tangential)


@dataclass(frozen=True)
class FourQuadrantCurves:
    """Fourier coefficients of ``C_T*(beta)`` and ``C_Q*(beta)``.

    Attributes
    ----------
    thrust_cosine, thrust_sine : tuple of float
        ``A_k`` and ``B_k``, k = 0..order, of the thrust coefficient (``B_0 = 0``).
    torque_cosine, torque_sine : tuple of float
        The same for the torque coefficient.
    """

    thrust_cosine: tuple[float, ...]
    thrust_sine: tuple[float, ...]
    torque_cosine: tuple[float, ...]
    torque_sine: tuple[float, ...]

    def thrust_coefficient(self, beta: ArrayLike) -> FloatArray:
        """``C_T*`` at the pitch angle(s) ``beta`` [rad].

        >>> c = fit_four_quadrant(ThrusterParameters())
        >>> round(float(c.thrust_coefficient(0.0)) / COEFFICIENT_SCALE, 4)
        0.445
        """
        return _series(self.thrust_cosine, self.thrust_sine, beta)

    def torque_coefficient(self, beta: ArrayLike) -> FloatArray:
        """``C_Q*`` at the pitch angle(s) ``beta`` [rad].

        >>> c = fit_four_quadrant(ThrusterParameters())
        >>> round(float(c.torque_coefficient(math.pi)) / COEFFICIENT_SCALE, 4)
        -0.0628
        """
        return _series(self.torque_cosine, self.torque_sine, beta)


def _series(cosine: Sequence[float], sine: Sequence[float], beta: ArrayLike) -> FloatArray:
    angle = np.asarray(beta, dtype=float)
    orders = np.arange(len(cosine))
    phase = angle[..., None] * orders
    return np.asarray(np.cos(phase) @ np.asarray(cosine) + np.sin(phase) @ np.asarray(sine))


def fit_four_quadrant(parameters: ThrusterParameters) -> FourQuadrantCurves:
    """Fourier series of ``C_T*`` and ``C_Q*`` fitted to the parameters' curves.

    The fit is described in the module docstring; results are cached per set of
    open-water coefficients.

    >>> c = fit_four_quadrant(ThrusterParameters())
    >>> len(c.thrust_cosine)
    6
    """
    p = parameters
    return _fit(p.kt0_ahead, p.kq0_ahead, p.kt0_astern, p.kq0_astern, p.kt_slope, p.kq_slope)


@lru_cache(maxsize=32)
def _fit(
    kt0_ahead: float,
    kq0_ahead: float,
    kt0_astern: float,
    kq0_astern: float,
    kt_slope: float,
    kq_slope: float,
) -> FourQuadrantCurves:
    thrust = _fit_one(kt0_ahead, kt0_astern, kt_slope, LOCKED_THRUST_COEFFICIENT)
    torque = _fit_one(kq0_ahead, kq0_astern, kq_slope, LOCKED_TORQUE_COEFFICIENT)
    return FourQuadrantCurves(thrust[0], thrust[1], torque[0], torque[1])


def _linear_target(beta: FloatArray, k0: float, slope: float, sign: float) -> FloatArray:
    # C* = scale·K0·(1 + slope·J)·cos²(beta), with J = 0.7·pi·tan(beta).
    cosine, sine = np.cos(beta), np.sin(beta)
    return sign * COEFFICIENT_SCALE * k0 * (cosine**2 + 0.7 * math.pi * slope * sine * cosine)


def _fit_one(
    k0_ahead: float, k0_astern: float, slope: float, locked: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    low, high = (math.atan(j / (0.7 * math.pi)) for j in FIT_ADVANCE_RANGE)
    ahead = np.linspace(low, high, 61)
    # Astern rotation: J seen from the propeller is 0.7·pi·tan(beta) again near ±180°.
    astern = np.concatenate((np.linspace(-math.pi, -math.pi + high, 41),
                             np.linspace(math.pi + low, math.pi, 21)))
    locked_angles = np.array([math.pi / 2, -math.pi / 2])
    beta = np.concatenate((ahead, astern, locked_angles))
    target = np.concatenate((
        _linear_target(ahead, k0_ahead, slope, 1.0),
        _linear_target(astern, k0_astern, slope, -1.0),
        [-locked, locked],
    ))
    weight = np.concatenate((np.ones(ahead.size), np.full(astern.size, 0.5), [2.0, 2.0]))
    orders = np.arange(SERIES_ORDER + 1)

    def basis(angle: FloatArray) -> FloatArray:
        phase = np.outer(angle, orders)
        return np.hstack((np.cos(phase), np.sin(phase[:, 1:])))

    design = basis(beta) * weight[:, None]
    penalty = _SMOOTHNESS * np.diag(np.concatenate((orders, orders[1:])) ** 2.0)
    stacked = np.vstack((design, penalty))
    observed = np.concatenate((target * weight, np.zeros(penalty.shape[0])))
    constraints = basis(np.array([0.0, math.pi]))
    values = COEFFICIENT_SCALE * np.array([k0_ahead, -k0_astern])
    size = stacked.shape[1]
    system = np.block([[stacked.T @ stacked, constraints.T],
                       [constraints, np.zeros((2, 2))]])
    solution = np.linalg.solve(system, np.concatenate((stacked.T @ observed, values)))
    coefficients = solution[:size]
    cosine = tuple(float(a) for a in coefficients[: SERIES_ORDER + 1])
    sine = (0.0, *(float(b) for b in coefficients[SERIES_ORDER + 1:]))
    return cosine, sine


def linear_curve_error(parameters: ThrusterParameters) -> tuple[float, float]:
    """Largest ``|K_T - K_T,linear|`` and ``|K_Q - K_Q,linear|`` for ``0 <= J <= 0.6632``.

    >>> kt, kq = linear_curve_error(ThrusterParameters())
    >>> kt < 2e-4 and kq < 3e-5
    True
    """
    p = parameters
    curves = fit_four_quadrant(p)
    advance = np.linspace(0.0, FIT_ADVANCE_RANGE[1], 200)
    beta = np.arctan(advance / (0.7 * math.pi))
    scale = COEFFICIENT_SCALE * np.cos(beta) ** 2
    kt = curves.thrust_coefficient(beta) / scale
    kq = curves.torque_coefficient(beta) / scale
    kt_error = np.max(np.abs(kt - p.kt0_ahead * (1.0 + p.kt_slope * advance)))
    kq_error = np.max(np.abs(kq - p.kq0_ahead * (1.0 + p.kq_slope * advance)))
    return float(kt_error), float(kq_error)


def four_quadrant_loads(
    speed: ArrayLike, advance_speed: ArrayLike, parameters: ThrusterParameters
) -> tuple[FloatArray, FloatArray]:
    """Thrust and torque ``(T, Q)`` [N, N·m] of one propeller in any quadrant.

    ``speed`` is ``n`` [rev/s], ``advance_speed`` is ``V_A`` [m/s]; both may be arrays.

    >>> p = ThrusterParameters()
    >>> thrust, torque = four_quadrant_loads(2.0, 0.0, p)
    >>> round(float(thrust) / 1e3), round(float(torque) / 1e3)
    (467, 280)
    >>> thrust, torque = four_quadrant_loads(0.0, 1.0, p)
    >>> bool(thrust < 0 and torque < 0)
    True
    """
    bank = PropellerBank([parameters])
    thrust, torque = bank.loads(
        np.asarray(speed, dtype=float)[..., None], np.asarray(advance_speed, dtype=float)[..., None]
    )
    return thrust[..., 0], torque[..., 0]


class PropellerBank:
    """Four-quadrant loads of several propellers at once, vectorised with numpy.

    Parameters
    ----------
    parameters
        One :class:`~dpfdi.plant.parameters.ThrusterParameters` per propeller;
        the last axis of every array passed to :meth:`loads` runs over them.

    Examples
    --------
    >>> bank = PropellerBank([ThrusterParameters()] * 2)
    >>> thrust, torque = bank.loads(np.array([2.0, -2.0]), np.zeros(2))
    >>> [round(t / 1e3) for t in thrust]
    [467, -364]
    """

    def __init__(self, parameters: Sequence[ThrusterParameters]) -> None:
        self.parameters = tuple(parameters)
        curves = [fit_four_quadrant(p) for p in self.parameters]
        diameter = np.array([p.diameter for p in self.parameters])
        density = np.array([p.water_density for p in self.parameters])
        self.tangential_per_speed = 0.7 * math.pi * diameter
        thrust_scale = 0.5 * density * math.pi * diameter**2 / 4.0
        #: ½·rho·pi·D²/4 and ½·rho·pi·D³/4 of each propeller, shape (2, propellers).
        self.scales = np.array([thrust_scale, thrust_scale * diameter])
        # cos(k·beta) for k = 0..order, then sin(k·beta) = cos(k·beta - pi/2).
        orders = np.arange(SERIES_ORDER + 1, dtype=float)
        self.orders = np.concatenate((orders, orders))
        self.offsets = np.concatenate((np.zeros(orders.size), np.full(orders.size, math.pi / 2)))
        #: Fourier coefficients, shape (2, propellers, 2·(order + 1)): thrust, torque.
        self.series = np.array([
            [c.thrust_cosine + c.thrust_sine for c in curves],
            [c.torque_cosine + c.torque_sine for c in curves],
        ])
        # The same as one block matrix from the flattened (propellers × terms) cosines to
        # (C_T* of each propeller, then C_Q* of each): one product per evaluation.
        count, terms = self.series.shape[1:]
        self.block_series = np.zeros((count * terms, 2 * count))
        for quantity in range(2):
            for k in range(count):
                self.block_series[k * terms:(k + 1) * terms, quantity * count + k] = (
                    self.series[quantity, k]
                )

    def coefficients_at(self, speed: FloatArray, advance_speed: FloatArray) -> FloatArray:
        """``C_T*`` and ``C_Q*`` stacked on a new first axis, eqs. (17)–(20)."""
        beta = np.arctan2(advance_speed, self.tangential_per_speed * speed)
        trig = np.cos(np.multiply.outer(beta, self.orders) - self.offsets)
        series = self.series.reshape(
            (2,) + (1,) * (trig.ndim - 2) + self.series.shape[1:]
        )
        return np.asarray((series * trig).sum(axis=-1))

    def loads(
        self,
        speed: FloatArray,
        advance_speed: FloatArray,
        thrust_factor: ArrayLike = 1.0,
        torque_factor: ArrayLike = 1.0,
    ) -> tuple[FloatArray, FloatArray]:
        """Thrust and torque [N, N·m] of each propeller, eqs. (17)–(19).

        The last axis of ``speed`` and ``advance_speed`` runs over the propellers.
        ``thrust_factor`` and ``torque_factor`` multiply ``C_T*`` and ``C_Q*``
        (fouling); they broadcast against the arrays.
        """
        speed = np.asarray(speed, dtype=float)
        advance_speed = np.asarray(advance_speed, dtype=float)
        tangential = self.tangential_per_speed * speed
        relative_squared = advance_speed * advance_speed + tangential * tangential
        thrust_coefficient, torque_coefficient = self.coefficients_at(speed, advance_speed)
        thrust = self.scales[0] * np.asarray(thrust_factor, dtype=float) * thrust_coefficient
        torque = self.scales[1] * np.asarray(torque_factor, dtype=float) * torque_coefficient
        return thrust * relative_squared, torque * relative_squared

    def load_matrix(self, thrust_factor: ArrayLike, torque_factor: ArrayLike) -> FloatArray:
        """:attr:`block_series` scaled to give thrust and torque over ``V_r²``.

        ``thrust_factor`` and ``torque_factor`` (one value or one per propeller)
        multiply C_T* and C_Q*. For :meth:`fast_loads`.
        """
        factors = np.empty((2, len(self.parameters)))
        factors[0] = thrust_factor
        factors[1] = torque_factor
        column_scale = (self.scales * factors).reshape(-1)
        return np.asarray(self.block_series * column_scale)

    def fast_loads(
        self, speed: FloatArray, advance_speed: FloatArray, load_matrix: FloatArray
    ) -> FloatArray:
        """Thrust and torque, shape (2, propellers), for 1-D ``speed`` and ``advance_speed``.

        The vessel simulation's inner loop: the same numbers as :meth:`loads`
        with a fixed, small number of numpy calls.

        >>> bank = PropellerBank([ThrusterParameters()] * 2)
        >>> fast = bank.fast_loads(np.array([2.0, -1.0]), np.array([0.5, 0.2]),
        ...                        bank.load_matrix(1.0, 1.0))
        >>> bool(np.allclose(fast, bank.loads(np.array([2.0, -1.0]), np.array([0.5, 0.2]))))
        True
        """
        tangential = self.tangential_per_speed * speed
        beta = np.arctan2(advance_speed, tangential)
        trig = np.cos(beta[:, None] * self.orders - self.offsets)
        coefficient = (trig.reshape(-1) @ load_matrix).reshape(2, -1)
        return np.asarray(coefficient * (advance_speed * advance_speed + tangential * tangential))
