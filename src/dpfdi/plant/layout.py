"""Where the vessel's thrusters are and which way they push.

The default follows Fossen's OSV (``osv.m``): two bow tunnel thrusters at
x = 37 m and 35 m on the centre line and two stern azimuths at x = -41.5 m,
y = ±7 m. The azimuths are held at fixed angles, +30° (starboard unit) and
-30° (port unit) from the bow, so the aft pair can also push sideways and the
allocation stays well conditioned. Every thruster is the 4 MW unit of
:class:`~dpfdi.plant.parameters.ThrusterParameters`, so the models, instruments
and configuration made for one thruster apply to each unchanged.

Axes: x forward, y to starboard, yaw positive clockwise seen from above (NED).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError
from dpfdi.plant.parameters import ThrusterParameters

__all__ = ["ThrusterLayout"]

FloatArray = NDArray[np.float64]


def _default_parameters() -> tuple[ThrusterParameters, ...]:
    return (ThrusterParameters(),) * 4


@dataclass(frozen=True)
class ThrusterLayout:
    """Positions, directions and parameters of the vessel's thrusters.

    Attributes
    ----------
    names : tuple of str
        Column prefixes of the thrusters ("T1".."T4").
    kinds : tuple of str
        "tunnel" or "azimuth" (documentation and reporting only).
    longitudinal, lateral : tuple of float
        Position x forward of midships and y to starboard [m].
    angles : tuple of float
        Direction of positive thrust, degrees from the bow, positive to starboard.
    parameters : tuple of ThrusterParameters
        Drive, shaft and propeller of each thruster.

    Examples
    --------
    >>> layout = ThrusterLayout()
    >>> layout.count, layout.names[2], layout.kinds[2]
    (4, 'T3', 'azimuth')
    >>> layout.configuration.round(2)[:, 0]
    array([ 0.,  1., 37.])
    """

    names: tuple[str, ...] = ("T1", "T2", "T3", "T4")
    kinds: tuple[str, ...] = ("tunnel", "tunnel", "azimuth", "azimuth")
    longitudinal: tuple[float, ...] = (37.0, 35.0, -41.5, -41.5)
    lateral: tuple[float, ...] = (0.0, 0.0, 7.0, -7.0)
    angles: tuple[float, ...] = (90.0, 90.0, 30.0, -30.0)
    parameters: tuple[ThrusterParameters, ...] = field(default_factory=_default_parameters)

    def __post_init__(self) -> None:
        count = len(self.names)
        if count == 0:
            raise ConfigError("a thruster layout needs at least one thruster")
        for name in ("kinds", "longitudinal", "lateral", "angles", "parameters"):
            values: Sequence[object] = getattr(self, name)
            if len(values) != count:
                raise ConfigError(
                    f"layout {name} has {len(values)} entries for {count} thrusters"
                )
        if len(set(self.names)) != count or any("." in n or not n for n in self.names):
            raise ConfigError(f"thruster names must be distinct, non-empty, without '.': "
                              f"{self.names!r}")
        for kind in self.kinds:
            if kind not in ("tunnel", "azimuth"):
                raise ConfigError(f"thruster kind must be 'tunnel' or 'azimuth', got {kind!r}")
        for value in (*self.longitudinal, *self.lateral, *self.angles):
            if not math.isfinite(value):
                raise ConfigError(f"thruster positions and angles must be finite, got {value!r}")

    @property
    def count(self) -> int:
        """Number of thrusters."""
        return len(self.names)

    def index(self, thruster: int | str) -> int:
        """Position of a thruster given by 0-based index or by name.

        >>> ThrusterLayout().index("T2"), ThrusterLayout().index(3)
        (1, 3)
        """
        if isinstance(thruster, str):
            if thruster not in self.names:
                raise ConfigError(
                    f"unknown thruster {thruster!r}; expected one of {', '.join(self.names)}"
                )
            return self.names.index(thruster)
        if not 0 <= thruster < self.count:
            raise ConfigError(f"thruster index {thruster} out of range 0..{self.count - 1}")
        return int(thruster)

    @property
    def directions(self) -> tuple[FloatArray, FloatArray]:
        """Cosine and sine of each thrust direction."""
        radians = np.radians(np.asarray(self.angles, dtype=float))
        return np.cos(radians), np.sin(radians)

    @property
    def configuration(self) -> FloatArray:
        """Thrust configuration matrix B (3 × thrusters): unit thrust → (X, Y, N).

        Column k is ``(cos a, sin a, x·sin a - y·cos a)``.
        """
        cosine, sine = self.directions
        x = np.asarray(self.longitudinal, dtype=float)
        y = np.asarray(self.lateral, dtype=float)
        return np.vstack((cosine, sine, x * sine - y * cosine))

    @property
    def effective_configuration(self) -> FloatArray:
        """B with each column scaled by the thrust-deduction factor (1 - t_T)."""
        deduction = np.array([1.0 - p.thrust_deduction for p in self.parameters])
        return np.asarray(self.configuration * deduction)
