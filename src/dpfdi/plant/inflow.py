"""Unmeasured inflow at the propeller of a thruster in station keeping.

A thruster's step test is recorded at the quay (V_A = 0); at sea the water arriving
at the propeller moves with the current, the vessel's motion and the waves, and no
instrument of the thruster measures it. Its advance speed is modelled as

    V_A(t) = c·(1 + m(t)) + v(t)

- ``c`` the current through the propeller [m/s] (up to about 0.5 m/s), varying
  slowly: ``m`` is an Ornstein–Uhlenbeck process of standard deviation
  ``current_variation`` (relative) and correlation time ``current_time``;
- ``v`` a band-limited variation (vessel surge in the DP loop, wave groups, wave
  orbital velocity at the propeller): a sum of ``components`` sinusoids with
  periods drawn log-uniformly in ``[shortest_period, longest_period]`` (10 s to
  2 min), equal amplitude per component and random phases, scaled so that its
  standard deviation is ``peak / 3`` — ``peak`` is the level exceeded about 0.3 %
  of the time.

Every draw comes from ``seed``; :data:`INFLOW_LEVELS` names the settings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError

__all__ = ["INFLOW_LEVELS", "Inflow"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Inflow:
    """Advance speed at the propeller that no instrument measures.

    >>> inflow = Inflow(current=0.3, peak=0.3, seed=1)
    >>> v = inflow.advance_speed(np.arange(0.0, 3600.0, 0.1))
    >>> bool(0.2 < v.mean() < 0.4), bool(0.07 < v.std() < 0.14)
    (True, True)
    >>> float(Inflow().advance_speed(np.arange(3.0))[1])
    0.0
    """

    current: float = 0.0
    current_variation: float = 0.1
    current_time: float = 900.0
    peak: float = 0.0
    shortest_period: float = 10.0
    longest_period: float = 120.0
    components: int = 24
    seed: int = 0

    def __post_init__(self) -> None:
        checks = {
            "current_variation": self.current_variation >= 0,
            "current_time": self.current_time > 0,
            "peak": self.peak >= 0,
            "shortest_period": self.shortest_period > 0,
            "longest_period": self.longest_period >= self.shortest_period,
            "components": self.components >= 1,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(
                    f"inflow {name} = {getattr(self, name)!r} is out of range "
                    "(periods and time positive, longest ≥ shortest, peak and variation ≥ 0)"
                )

    @classmethod
    def level(cls, name: str, seed: int = 0) -> Inflow:
        """One of :data:`INFLOW_LEVELS` ("none", "light", "moderate", "rough")."""
        if name not in INFLOW_LEVELS:
            raise ConfigError(
                f"unknown inflow {name!r}; expected one of {', '.join(INFLOW_LEVELS)}"
            )
        current, peak = INFLOW_LEVELS[name]
        return cls(current=current, peak=peak, seed=seed)

    @property
    def active(self) -> bool:
        """Whether the inflow is anything but zero."""
        return self.current != 0.0 or self.peak > 0.0

    def advance_speed(self, times: FloatArray) -> FloatArray:
        """V_A at each time [m/s]."""
        times = np.asarray(times, dtype=float)
        if not self.active:
            return np.zeros_like(times)
        rng = np.random.default_rng(self.seed)
        slow = np.zeros_like(times)
        if self.current != 0.0 and self.current_variation > 0:
            dt = np.diff(times, prepend=times[0])
            decay = np.exp(-dt / self.current_time)
            shocks = rng.standard_normal(len(times)) * np.sqrt(1.0 - decay**2)
            state = rng.standard_normal()
            for i in range(len(times)):
                state = decay[i] * state + shocks[i]
                slow[i] = state
            slow *= self.current_variation
        variation = np.zeros_like(times)
        if self.peak > 0:
            periods = np.exp(rng.uniform(
                math.log(self.shortest_period), math.log(self.longest_period), self.components
            ))
            phases = rng.uniform(0.0, 2.0 * math.pi, self.components)
            amplitude = (self.peak / 3.0) * math.sqrt(2.0 / self.components)
            for period, phase in zip(periods, phases, strict=True):
                variation += amplitude * np.sin(2.0 * math.pi * times / period + phase)
        return np.asarray(self.current * (1.0 + slow) + variation)


#: Named inflow settings: (current [m/s], peak of the variation [m/s]).
INFLOW_LEVELS: dict[str, tuple[float, float]] = {
    "none": (0.0, 0.0),
    "light": (0.1, 0.05),
    "moderate": (0.25, 0.15),
    "rough": (0.5, 0.3),
}
