"""Torque set-point profiles: step test, ramps and station keeping.

A profile maps sample times to torque set-points ``SP_Q`` [N·m]. Levels are
given as fractions of the rated torque so a profile fits any thruster.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ParameterError

__all__ = ["PROFILES", "Profile", "Ramp", "StationKeeping", "StepTest", "make_profile"]

FloatArray = NDArray[np.float64]

#: Step-test levels: several amplitudes ahead and astern, returning through zero.
DEFAULT_STEP_LEVELS: tuple[float, ...] = (
    0.2, 0.5, 0.8, 0.35, 1.0, 0.6, 0.0, -0.3, -0.6, -0.15, 0.45, 0.9, 0.25, 0.7,
)


class Profile(ABC):
    """Base interface: ``setpoint(times, rated_torque)`` returns SP_Q at each time."""

    @abstractmethod
    def setpoint(self, times: FloatArray, rated_torque: float) -> FloatArray:
        """Torque set-point at each sample time [N·m]."""


@dataclass(frozen=True)
class StepTest(Profile):
    """Steps between levels held for ``dwell`` seconds each, cycling through ``levels``.

    >>> StepTest(levels=(0.5, -0.5), dwell=10.0).setpoint(np.array([0.0, 10.0, 20.0]), 100.0)
    array([ 50., -50.,  50.])
    """

    levels: Sequence[float] = DEFAULT_STEP_LEVELS
    dwell: float = 20.0

    def setpoint(self, times: FloatArray, rated_torque: float) -> FloatArray:
        index = np.floor(times / self.dwell).astype(int) % len(self.levels)
        return np.asarray(self.levels, dtype=float)[index] * rated_torque


@dataclass(frozen=True)
class Ramp(Profile):
    """Linear ramps between ``levels`` taking ``duration`` seconds each, then a hold.

    >>> Ramp(levels=(0.0, 1.0), ramp_time=10.0, hold=0.0).setpoint(np.array([5.0]), 100.0)
    array([50.])
    """

    levels: Sequence[float] = (0.1, 0.9, 0.3, -0.5, 0.6)
    ramp_time: float = 30.0
    hold: float = 10.0

    def setpoint(self, times: FloatArray, rated_torque: float) -> FloatArray:
        levels = np.asarray(self.levels, dtype=float)
        period = self.ramp_time + self.hold
        segment = np.floor(times / period).astype(int)
        start = levels[segment % len(levels)]
        end = levels[(segment + 1) % len(levels)]
        phase = np.clip((times - segment * period) / self.ramp_time, 0.0, 1.0)
        return (start + (end - start) * phase) * rated_torque


@dataclass(frozen=True)
class StationKeeping(Profile):
    """Constant demand with small random variations (a first-order filtered noise).

    The variation is an Ornstein–Uhlenbeck process with standard deviation
    ``variation`` (fraction of rated torque) and correlation time ``correlation``.

    >>> p = StationKeeping(seed=1).setpoint(np.arange(0.0, 600.0, 0.1), 1.0)
    >>> bool(abs(p.mean() - 0.5) < 0.05)
    True
    """

    demand: float = 0.5
    variation: float = 0.08
    correlation: float = 20.0
    seed: int = 0

    def setpoint(self, times: FloatArray, rated_torque: float) -> FloatArray:
        rng = np.random.default_rng(self.seed)
        dt = np.diff(times, prepend=times[0])
        values = np.empty_like(times)
        state = 0.0
        for i, step in enumerate(dt):
            decay = np.exp(-step / self.correlation)
            state = decay * state + self.variation * np.sqrt(1 - decay**2) * rng.standard_normal()
            values[i] = state
        return (self.demand + values) * rated_torque


PROFILES = ("step", "ramp", "station")


def make_profile(name: str, seed: int = 0) -> Profile:
    """Build a profile by its command-line name ``step``, ``ramp`` or ``station``.

    >>> make_profile("step").dwell
    20.0
    """
    if name == "step":
        return StepTest()
    if name == "ramp":
        return Ramp()
    if name == "station":
        return StationKeeping(seed=seed)
    raise ParameterError(f"unknown profile {name!r}; expected one of {', '.join(PROFILES)}")
