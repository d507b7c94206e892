"""Checks of constructor parameters: fail at construction, naming the parameter.

A wrong threshold or rate must never reach a running vessel: every constructor of
a test, filter or option set checks its parameters with these functions and raises
:class:`~dpfdi.errors.ParameterError` as ``OWNER: NAME VALUE: expected ...``.

>>> positive("GaussianSmoother", "sample_rate", 0)
Traceback (most recent call last):
dpfdi.errors.ParameterError: GaussianSmoother: sample_rate 0: expected a positive number
>>> count("DriftGlr", "window", 3.0)
3
"""

from __future__ import annotations

import math
from numbers import Real

from dpfdi.errors import ParameterError

__all__ = ["above", "count", "finite", "non_negative", "positive", "probability"]


def _number(
    owner: str, name: str, value: object, expected: str, infinite: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value) or (
            not infinite and math.isinf(value)):
        raise ParameterError(f"{owner}: {name} {value!r}: expected {expected}")
    return float(value)


def positive(owner: str, name: str, value: object, *, infinite: bool = False) -> float:
    """A number above 0: finite, or also infinite when ``infinite`` (a test never alarms)."""
    number = _number(owner, name, value, "a positive number", infinite)
    if number <= 0:
        raise ParameterError(f"{owner}: {name} {value!r}: expected a positive number")
    return number


def finite(owner: str, name: str, value: object) -> float:
    """A finite number."""
    return _number(owner, name, value, "a finite number")


def non_negative(owner: str, name: str, value: object) -> float:
    """A finite number of 0 or more."""
    number = _number(owner, name, value, "a number of 0 or more")
    if number < 0:
        raise ParameterError(f"{owner}: {name} {value!r}: expected a number of 0 or more")
    return number


def above(
    owner: str, name: str, value: object, bound: float, *, infinite: bool = False
) -> float:
    """A number above ``bound``: finite, or also infinite when ``infinite``."""
    number = _number(owner, name, value, f"a number above {bound:g}", infinite)
    if number <= bound:
        raise ParameterError(f"{owner}: {name} {value!r}: expected a number above {bound:g}")
    return number


def probability(owner: str, name: str, value: object) -> float:
    """A probability strictly between 0 and 1."""
    number = _number(owner, name, value, "a probability between 0 and 1")
    if not 0.0 < number < 1.0:
        raise ParameterError(f"{owner}: {name} {value!r}: expected a probability between 0 "
                             "and 1")
    return number


def count(owner: str, name: str, value: object, minimum: int = 1) -> int:
    """A whole number of at least ``minimum``."""
    number = _number(owner, name, value, f"a whole number of at least {minimum}")
    if number != int(number) or number < minimum:
        raise ParameterError(f"{owner}: {name} {value!r}: expected a whole number of at "
                             f"least {minimum}")
    return int(number)
