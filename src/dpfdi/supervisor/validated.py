"""Validated signals: the value of each physical variable the DP controller should use.

From the healthy instruments of the variable (their mean), or — when none is
healthy — from the other variables through the identified virtual sensor, with a
quality flag: ``good`` (two or more healthy instruments and no fault pending, or
one healthy instrument whose twins are all isolated as faulty: the model
functions still check it), ``uncertain`` (a single healthy instrument otherwise,
a fault detected but not yet isolated, or the virtual sensor), ``bad`` (no value).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass

from dpfdi.enums import Quality
from dpfdi.identify.virtual import VirtualSensor

__all__ = ["ValidatedSignal", "validate"]


@dataclass(frozen=True)
class ValidatedSignal:
    """One variable at one time."""

    time: float
    variable: str
    value: float
    quality: Quality
    origin: str


def validate(
    time: float,
    variables: Mapping[str, tuple[str, ...]],
    reading: Mapping[str, float],
    unhealthy: Collection[str],
    pending: bool,
    virtual: Mapping[str, VirtualSensor],
    isolated: Collection[str] = (),
) -> list[ValidatedSignal]:
    """Validated value of every variable from one sample.

    ``isolated``: the instruments isolated as faulty (a subset of ``unhealthy``).

    >>> variables = {"speed": ("n", "n_r")}
    >>> [s.quality for s in validate(0.0, variables, {"n": 1.0, "n_r": 1.02}, (), False, {})]
    ['good']
    >>> validate(0.0, variables, {"n": 1.0, "n_r": 1.02}, ("n_r",), False, {})[0].origin
    'n'
    >>> [(s.origin, s.quality) for s in validate(
    ...     0.0, variables, {"n": 1.0, "n_r": 1.02}, ("n",), False, {}, isolated=("n",))]
    [('n_r', 'good')]
    """
    signals: dict[str, ValidatedSignal] = {}
    missing = []
    for name, sensors in variables.items():
        healthy = [
            s for s in sensors if s not in unhealthy and math.isfinite(reading.get(s, math.nan))
        ]
        if not healthy:
            missing.append(name)
            continue
        value = sum(reading[s] for s in healthy) / len(healthy)
        checked = len(healthy) >= 2 or all(
            s in isolated for s in sensors if s not in healthy)
        quality = Quality.GOOD if checked and not pending else Quality.UNCERTAIN
        signals[name] = ValidatedSignal(time, name, value, quality, "+".join(healthy))
    for name in missing:
        sensor = virtual.get(name)
        inputs = {k: s.value for k, s in signals.items()}
        if sensor is not None and all(i in inputs for i in sensor.inputs):
            estimate = sensor.estimate(inputs)
            if math.isfinite(estimate):
                signals[name] = ValidatedSignal(time, name, estimate, Quality.UNCERTAIN, "model")
                continue
        signals[name] = ValidatedSignal(time, name, math.nan, Quality.BAD, "none")
    return [signals[name] for name in variables]
