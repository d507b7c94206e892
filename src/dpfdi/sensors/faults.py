"""Sensor faults, eqs. (1)–(4) of the paper plus complete failure.

A fault changes a sensor's *reading*, never the plant. Each fault is active from
``start`` to ``end`` (``None``: until the end of the record); several faults may
be composed on one sensor and are applied in the order given.

Fault specification syntax (command line ``--fault``)::

    SENSOR:TYPE[=VALUE]@START[-END]

=========  ==================================  ===========================
TYPE       reading while active                VALUE
=========  ==================================  ===========================
bias       x* + b                       (1)    b, sensor units
drift      x* + a·(t - t_f)             (2)    a, sensor units per second
precision  x* + e,  e ~ N(0, sigma²)    (3)    sigma, sensor units
gain       c·x*                         (4)    c (``multiplicative`` too)
stuck      value (default: last reading)       optional stuck value
=========  ==================================  ===========================

Examples: ``ia_r:bias=200@60``, ``n:drift=0.002@30-300``, ``va_r:stuck@90``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from dpfdi.checks import above, finite, non_negative
from dpfdi.errors import ConfigError

__all__ = [
    "FAULT_TYPES",
    "Bias",
    "Drift",
    "Fault",
    "Gain",
    "Precision",
    "Stuck",
    "parse_fault",
]

FloatArray = NDArray[np.float64]
Generator = np.random.Generator


@dataclass(frozen=True)
class Fault(ABC):
    """A fault on one sensor, active on ``start <= t < end``."""

    sensor: str
    start: float
    end: float | None = None
    kind: ClassVar[str] = ""

    def __post_init__(self) -> None:
        owner = type(self).__name__
        non_negative(owner, "start", self.start)
        if self.end is not None:
            above(owner, "end", self.end, self.start)
        for name in ("size", "rate", "factor"):
            if hasattr(self, name):
                finite(owner, name, getattr(self, name))
        if hasattr(self, "sigma"):
            non_negative(owner, "sigma", self.sigma)
        value = getattr(self, "value", None)
        if value is not None:
            finite(owner, "value", value)

    def active(self, time: FloatArray) -> NDArray[np.bool_]:
        """Boolean mask of the samples at which the fault is active."""
        mask = time >= self.start
        if self.end is not None:
            mask &= time < self.end
        return mask

    def apply(self, time: FloatArray, reading: FloatArray, rng: Generator) -> FloatArray:
        """Return a copy of ``reading`` with the fault applied where it is active."""
        out = np.array(reading, dtype=float, copy=True)
        mask = self.active(time)
        if mask.any():
            out[mask] = self._faulty(time[mask], out[mask], out[: np.argmax(mask)], rng)
        return out

    @abstractmethod
    def _faulty(
        self, time: FloatArray, reading: FloatArray, before: FloatArray, rng: Generator
    ) -> FloatArray:
        """Faulty readings for the active samples; ``before`` holds the earlier readings."""



@dataclass(frozen=True)
class Bias(Fault):
    """Constant offset, eq. (1): ``x = x* + b``.

    >>> Bias("ia", start=1.0, size=5.0).apply(np.arange(3.0), np.zeros(3), None)
    array([0., 5., 5.])
    """

    size: float = 0.0
    kind = "bias"

    def _faulty(
        self, time: FloatArray, reading: FloatArray, before: FloatArray, rng: Generator
    ) -> FloatArray:
        return reading + self.size


@dataclass(frozen=True)
class Drift(Fault):
    """Linear drift, eq. (2): ``x = x* + a·(t - t_f)``.

    >>> Drift("n", start=1.0, rate=0.5).apply(np.arange(4.0), np.zeros(4), None)
    array([0. , 0. , 0.5, 1. ])
    """

    rate: float = 0.0
    kind = "drift"

    def _faulty(
        self, time: FloatArray, reading: FloatArray, before: FloatArray, rng: Generator
    ) -> FloatArray:
        return reading + self.rate * (time - self.start)


@dataclass(frozen=True)
class Precision(Fault):
    """Precision degradation, eq. (3): ``x = x* + e`` with ``e ~ N(0, sigma²)``."""

    sigma: float = 0.0
    kind = "precision"

    def _faulty(
        self, time: FloatArray, reading: FloatArray, before: FloatArray, rng: Generator
    ) -> FloatArray:
        return reading + self.sigma * rng.standard_normal(reading.shape)


@dataclass(frozen=True)
class Gain(Fault):
    """Multiplicative fault, eq. (4): ``x = c·x*``.

    >>> Gain("va", start=0.0, factor=1.1).apply(np.arange(2.0), np.array([10.0, 20.0]), None)
    array([11., 22.])
    """

    factor: float = 1.0
    kind = "gain"

    def _faulty(
        self, time: FloatArray, reading: FloatArray, before: FloatArray, rng: Generator
    ) -> FloatArray:
        return reading * self.factor


@dataclass(frozen=True)
class Stuck(Fault):
    """Complete failure: the reading freezes at ``value`` (default: the last reading).

    >>> Stuck("n_r", start=2.0).apply(np.arange(4.0), np.array([1.0, 2.0, 3.0, 4.0]), None)
    array([1., 2., 2., 2.])
    """

    value: float | None = None
    kind = "stuck"

    def _faulty(
        self, time: FloatArray, reading: FloatArray, before: FloatArray, rng: Generator
    ) -> FloatArray:
        if self.value is not None:
            frozen = self.value
        elif before.size:
            frozen = float(before[-1])
        else:
            frozen = float(reading[0])
        return np.full_like(reading, frozen)


FAULT_TYPES = ("bias", "drift", "precision", "gain", "stuck")

_ALIASES = {"multiplicative": "gain", "shift": "bias", "offset": "bias", "freeze": "stuck"}

#: An example value of each fault type for messages, and the value that is no fault.
_EXAMPLE = {"bias": "1.0", "drift": "0.01", "precision": "1.0", "gain": "1.1"}
_NO_FAULT = {"bias": 0.0, "drift": 0.0, "gain": 1.0}


def parse_fault(spec: str, sensors: tuple[str, ...] | None = None) -> Fault:
    """Parse a fault specification ``SENSOR:TYPE[=VALUE]@START[-END]``.

    >>> parse_fault("ia_r:bias=200@60")
    Bias(sensor='ia_r', start=60.0, end=None, size=200.0)
    >>> parse_fault("n:drift=0.002@30-300")
    Drift(sensor='n', start=30.0, end=300.0, rate=0.002)
    >>> parse_fault("va:stuck@10")
    Stuck(sensor='va', start=10.0, end=None, value=None)
    >>> parse_fault("va:wobble=1@10")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dpfdi.errors.ConfigError: fault 'va:wobble=1@10': unknown type 'wobble'; expected one of ...
    """
    def fail(reason: str) -> ConfigError:
        return ConfigError(f"fault {spec!r}: {reason}")

    head, at, timing = spec.partition("@")
    if not at:
        raise fail("missing '@START' (expected SENSOR:TYPE[=VALUE]@START[-END])")
    sensor, colon, kind_value = head.partition(":")
    if not colon or not sensor:
        raise fail("expected SENSOR:TYPE[=VALUE]@START[-END]")
    if sensors is not None and sensor not in sensors:
        raise fail(f"unknown sensor {sensor!r}; expected one of {', '.join(sensors)}")
    kind, eq, raw_value = kind_value.partition("=")
    kind = _ALIASES.get(kind, kind)
    if kind not in FAULT_TYPES:
        raise fail(f"unknown type {kind!r}; expected one of {', '.join(FAULT_TYPES)}")
    start_text, dash, end_text = timing.partition("-")
    if not start_text.strip() and dash:
        raise fail(f"start {timing!r} is negative; a fault starts at 0 s or later")
    try:
        start = float(start_text)
        end = float(end_text) if dash else None
    except ValueError:
        raise fail(f"timing {timing!r}: expected START or START-END in seconds, "
                   "e.g. 120 or 120-300") from None
    if end is not None and end <= start:
        raise fail("end must be after start")
    value: float | None = None
    if eq:
        try:
            value = float(raw_value)
        except ValueError:
            raise fail(f"value {raw_value!r} must be a number") from None
    elif kind != "stuck":
        raise fail(f"type {kind!r} needs a value, e.g. {sensor}:{kind}={_EXAMPLE[kind]}"
                   f"@{start_text}")
    if value is not None and value == _NO_FAULT.get(kind):
        raise fail(f"{kind} {value:g} leaves the reading unchanged; expected another value, "
                   f"e.g. {sensor}:{kind}={_EXAMPLE[kind]}@{start_text}")
    if kind == "bias":
        return Bias(sensor, start, end, size=value or 0.0)
    if kind == "drift":
        return Drift(sensor, start, end, rate=value or 0.0)
    if kind == "precision":
        if value is None or value <= 0:
            raise fail("precision sigma must be positive")
        return Precision(sensor, start, end, sigma=value)
    if kind == "gain":
        return Gain(sensor, start, end, factor=1.0 if value is None else value)
    return Stuck(sensor, start, end, value=value)


def parse_thruster_faults(
    specs: list[str], thrusters: tuple[str, ...], sensors: tuple[str, ...] | None = None
) -> dict[str, list[Fault]]:
    """Faults of a vessel's sensors, each naming its thruster: ``THRUSTER.SENSOR:...``.

    >>> parse_thruster_faults(["T2.n:bias=0.05@600"], ("T1", "T2"))
    {'T2': [Bias(sensor='n', start=600.0, end=None, size=0.05)]}
    >>> parse_thruster_faults(["n:bias=0.05@600"], ("T1", "T2"))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    dpfdi.errors.ConfigError: fault 'n:bias=0.05@600': name its thruster, e.g. T1.n:bias=...
    """
    faults: dict[str, list[Fault]] = {}
    for spec in specs:
        thruster, dot, rest = spec.partition(".")
        if not dot or ":" in thruster:
            raise ConfigError(f"fault {spec!r}: name its thruster, e.g. {thrusters[0]}.{spec} "
                              f"(thrusters {', '.join(thrusters)})")
        if thruster not in thrusters:
            raise ConfigError(f"fault {spec!r}: unknown thruster {thruster!r}; expected one of "
                              f"{', '.join(thrusters)}")
        faults.setdefault(thruster, []).append(parse_fault(rest, sensors))
    return faults
