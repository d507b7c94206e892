"""The thruster's two functions over a frame's short window, compiled (numba).

On line a frame of the default thruster evaluates MVa and MVr with their noise
responses on a window of a few dozen samples: in numpy some eighty calls, each costing
more than its arithmetic. These steps give the same numbers (to rounding) in one call
per function: the products with the smoother's matrices of the window (its ends padded
as there), the power terms, the linearised noise response and its variance, with the
operations of :mod:`dpfdi.redundancy.functions` in the same order. Longer signals (a
record, a replay's chunk) stay numpy.

Importing this module imports numba; :mod:`~dpfdi.redundancy.functions` imports it when
a frame's window is first evaluated.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

import dpfdi.detect.compiled as detect_steps

__all__ = ["active_frame", "reactive_frame", "warm"]

FloatArray = NDArray[np.float64]

_ROOT_TWO = math.sqrt(2.0)


@njit(cache=True, inline="always")
def _through(signal: FloatArray, matrix: FloatArray, t: int) -> float:  # pragma: no cover
    """Sample ``t`` of ``signal @ matrix`` (the filter of a window as a matrix)."""
    total = 0.0
    for s in range(signal.shape[0]):
        total += signal[s] * matrix[s, t]
    return total


@njit(cache=True, inline="always")
def _nonnegative(value: float) -> float:  # pragma: no cover - compiled
    """``np.maximum(value, 0.0)``: a NaN stays, as does -0."""
    return value if value >= 0.0 or value != value else 0.0


@njit(cache=True)
def active_frame(
    current: FloatArray, voltage: FloatArray, resistance: float, current_noise: FloatArray,
    voltage_noise: FloatArray, g: FloatArray, g2: FloatArray,
) -> tuple[FloatArray, ...]:  # pragma: no cover - compiled
    """MVa's terms and noise of each group's window (groups, samples): the constant
    ``g*(V·I)``, the regressor ``-g*(I²)`` (groups, samples, 1), the variance, the
    sensitivities to the current's and the voltage's noise, and the sum of their squares."""
    groups, samples = current.shape
    constant = np.empty((groups, samples))
    regressors = np.empty((groups, samples, 1))
    variance = np.empty((groups, samples))
    by_current = np.empty((groups, samples))
    by_voltage = np.empty((groups, samples))
    spreads = np.empty((groups, samples))
    power = np.empty(samples)
    square = np.empty(samples)
    for k in range(groups):
        for s in range(samples):
            i, v = current[k, s], voltage[k, s]
            power[s] = v * i
            square[s] = i * i
            a = (v - 2.0 * resistance * i) * current_noise[k]
            b = i * voltage_noise[k]
            by_current[k, s], by_voltage[k, s] = a, b
            spreads[k, s] = a * a + b * b
        spread = spreads[k]
        for t in range(samples):
            constant[k, t] = _through(power, g, t)
            regressors[k, t, 0] = -_through(square, g, t)
            variance[k, t] = _nonnegative(_through(spread, g2, t))
    return constant, regressors, variance, by_current, by_voltage, spreads


@njit(cache=True)
def reactive_frame(
    speed: FloatArray, theta: FloatArray, noise: FloatArray, g: FloatArray, dg: FloatArray,
    g2: FloatArray, gdg: FloatArray, dg2: FloatArray,
) -> tuple[FloatArray, ...]:  # pragma: no cover - compiled
    """MVr's regressors (groups, samples, 4), its variance, its sensitivities (the first
    order's ``a`` and ``b``, the second order's) and their sums ``Σa²``, ``Σa·b``, ``Σb²``
    of each group's window; ``theta`` the four parameters (inertia, friction, load
    ahead, astern)."""
    groups, samples = speed.shape
    regressors = np.empty((groups, samples, 4))
    variance = np.empty((groups, samples))
    first_a = np.empty((groups, samples))
    first_b = np.empty((groups, samples))
    second_a = np.empty((groups, samples))
    second_b = np.empty((groups, samples))
    half, square = np.empty(samples), np.empty(samples)
    ahead, astern = np.empty(samples), np.empty(samples)
    smooths, crosses = np.empty((groups, samples)), np.empty((groups, samples))
    derivatives = np.empty((groups, samples))
    friction, inertia = theta[1], theta[0]
    static_scale, load_scale = 2.0 * friction, 3.0
    for k in range(groups):
        n = speed[k]
        smooth, cross, derivative = smooths[k], crosses[k], derivatives[k]
        level = noise[k] * noise[k]
        a2 = _ROOT_TWO * friction * level
        b2 = inertia / _ROOT_TWO * level
        for s in range(samples):
            sq = n[s] * n[s]
            cubic = sq * abs(n[s])
            square[s], half[s] = sq, sq / 2.0
            ahead[s] = cubic if n[s] >= 0 else 0.0
            astern[s] = cubic if n[s] < 0 else 0.0
        for t in range(samples):
            regressors[k, t, 0] = _through(half, dg, t)
            regressors[k, t, 1] = _through(square, g, t)
            regressors[k, t, 2] = _through(ahead, g, t)
            regressors[k, t, 3] = _through(astern, g, t)
            smoothed = _through(n, g, t)
            load = theta[2] if smoothed >= 0 else theta[3]
            static = static_scale * smoothed + load_scale * load * smoothed * abs(smoothed)
            a1 = static * noise[k]
            b1 = inertia * smoothed * noise[k]
            first_a[k, t], first_b[k, t] = a1, b1
            second_a[k, t], second_b[k, t] = a2, b2
            smooth[t] = a1 * a1 + a2 * a2
            cross[t] = a1 * b1 + a2 * b2
            derivative[t] = b1 * b1 + b2 * b2
        for t in range(samples):
            variance[k, t] = _nonnegative(_through(smooth, g2, t) + (
                2.0 * _through(cross, gdg, t) + _through(derivative, dg2, t)))
    return (regressors, variance, first_a, first_b, second_a, second_b, smooths, crosses,
            derivatives)


def warm() -> None:
    """Compile these and the tests' steps now (or load them from numba's cache)."""
    detect_steps.warm()
    window = np.ones((2, 4))
    matrix = np.eye(4)
    matrix.setflags(write=False)  # as the smoother's matrices are (a type of their own)
    active_frame(window, window, 0.1, np.ones(2), np.ones(2), matrix, matrix)
    reactive_frame(window, np.ones(4), np.ones(2), matrix, matrix, matrix, matrix, matrix)
