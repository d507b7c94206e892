"""The normal distribution function and chi-square quantiles, without scipy.

The tests' calibration and the fault estimates' intervals need only these two; scipy's
``special`` module costs a quarter of a second to import, more than a whole diagnosis,
so they are computed here from :func:`math.erfc` and :func:`math.lgamma` — to the last
digits scipy gives (``ndtr``, ``chdtri``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["chi_square_upper_quantile", "normal_cdf"]

_EPSILON = 1e-16
_ITERATIONS = 200
#: Relative step at which Newton's method stops: the tail's own rounding (its prefactor
#: ``exp(a·ln x - x - ln Γ(a))`` cancels digits for large ``a``) moves it by more.
_TOLERANCE = 1e-13
#: Terms of the series or the continued fraction at most (about 6·sqrt(a) are needed).
_TERMS = 1_000_000


def normal_cdf(x: ArrayLike) -> NDArray[np.float64]:
    """Standard normal distribution function, element-wise (scipy's ``ndtr``).

    >>> float(normal_cdf(1.959963984540054))
    0.975
    """
    values = np.asarray(x, dtype=float)
    flat = [0.5 * math.erfc(-v / math.sqrt(2.0)) for v in values.ravel().tolist()]
    return np.array(flat, dtype=float).reshape(values.shape)


def chi_square_upper_quantile(degrees: float, probability: float) -> float:
    """The ``x`` with ``P(X > x) = probability`` for ``X`` chi-square with ``degrees``
    degrees of freedom (scipy's ``chdtri``).

    Newton's method on the regularised upper incomplete gamma function, kept inside a
    bracket that bisection shrinks when a step would leave it.

    >>> round(chi_square_upper_quantile(10, 0.025), 6)
    20.483177
    """
    if degrees <= 0 or not 0.0 < probability < 1.0:
        raise ValueError("chi_square_upper_quantile: degrees must be positive and "
                         "probability strictly between 0 and 1")
    a = degrees / 2.0
    log_gamma = math.lgamma(a)
    low, high = 0.0, math.inf
    # Start from Wilson and Hilferty's cube-root normal approximation: a few steps remain.
    spread = 2.0 / (9.0 * degrees)
    guess = degrees * (1.0 - spread + _normal_upper_quantile(probability) * math.sqrt(spread)) ** 3
    x = guess if guess > 0.0 else max(degrees, 1e-3)
    for _ in range(_ITERATIONS):
        lower, upper = _regularised(a, x / 2.0, log_gamma)
        # The smaller tail is computed directly: the other, as one minus it, loses digits.
        excess = upper - probability if probability <= 0.5 else (1.0 - probability) - lower
        if excess > 0:
            low = x  # the tail is still too heavy: x lies further out
        else:
            high = x
        log_density = (a - 1.0) * math.log(x / 2.0) - x / 2.0 - log_gamma - math.log(2.0)
        density = math.exp(log_density)
        step = excess / density if density > 0 else math.inf
        proposal = x + step
        if not low < proposal < high:
            proposal = (low + high) / 2.0 if math.isfinite(high) else 2.0 * x
        if abs(proposal - x) <= _TOLERANCE * x:
            return proposal
        x = proposal
    return x


def _normal_upper_quantile(probability: float) -> float:
    """The ``z`` with ``P(Z > z) = probability`` (Newton's method from 0)."""
    z = 0.0
    for _ in range(_ITERATIONS):
        tail = 0.5 * math.erfc(z / math.sqrt(2.0))
        density = math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
        step = (tail - probability) / density
        z += step
        if abs(step) <= 1e-12 * max(1.0, abs(z)):
            break
    return z


def _regularised(a: float, x: float, log_gamma: float) -> tuple[float, float]:
    """``P(a, x)`` and ``Q(a, x)``: the series of ``P`` below ``a + 1``, Lentz's continued
    fraction of ``Q`` above, the other one minus it."""
    if x <= 0.0:
        return 0.0, 1.0
    prefactor = math.exp(-x + a * math.log(x) - log_gamma)
    if x < a + 1.0:
        term = total = 1.0 / a
        denominator = a
        for _ in range(_TERMS):
            denominator += 1.0
            term *= x / denominator
            total += term
            if abs(term) < abs(total) * _EPSILON:
                break
        return total * prefactor, 1.0 - total * prefactor
    tiny = 1e-300
    b = x + 1.0 - a
    c = 1.0 / tiny
    d = 1.0 / b
    fraction = d
    for i in range(1, _TERMS):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        fraction *= delta
        if abs(delta - 1.0) < _EPSILON:
            break
    return 1.0 - fraction * prefactor, fraction * prefactor
