"""Instruments of one thruster and the recording they produce.

Each instrument reads one true plant signal with Gaussian noise and optional
quantisation, at the sample rate of the simulation. Faults
(:mod:`dpfdi.sensors.faults`) are applied to the readings afterwards.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd

from dpfdi.checks import finite, non_negative
from dpfdi.errors import ConfigError
from dpfdi.sensors.faults import Fault

__all__ = ["COLUMNS", "DEFAULT_INSTRUMENTS", "Instrument", "Recordable", "measure"]

#: The CSV schema of a thruster recording, in order.
COLUMNS = ("time", "sp_q", "ia", "ia_r", "va", "va_r", "n", "n_r")


@dataclass(frozen=True)
class Instrument:
    """One measuring instrument.

    Attributes
    ----------
    name : str
        Column name in recordings (``ia_r`` is the redundant twin of ``ia``).
    signal : str
        The simulated plant's signal it reads, by name
        (:class:`~dpfdi.plant.response.Response`).
    unit : str
        Unit of the reading.
    noise : float
        Standard deviation of the Gaussian measurement noise, in ``unit``.
    quantum : float
        Quantisation step (0: none).
    offset : float
        Constant offset of the reading, in ``unit`` (a transmitter mounted lower).
    """

    name: str
    signal: str
    unit: str
    noise: float = 0.0
    quantum: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        non_negative("Instrument", "noise", self.noise)
        non_negative("Instrument", "quantum", self.quantum)
        finite("Instrument", "offset", self.offset)

    def read(self, true: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy, offset, quantised reading of the true signal."""
        value = np.asarray(true, dtype=float) + self.noise * rng.standard_normal(len(true))
        if self.offset != 0.0:
            value = value + self.offset
        if self.quantum > 0:
            value = np.round(value / self.quantum) * self.quantum
        return value


#: Instruments of the default DP thruster: 0.25 % noise of full scale on I_a, V_a, n.
DEFAULT_INSTRUMENTS: tuple[Instrument, ...] = (
    Instrument("sp_q", "setpoint", "N·m"),
    Instrument("ia", "current", "A", noise=10.0),
    Instrument("ia_r", "current", "A", noise=10.0),
    Instrument("va", "voltage", "V", noise=2.5),
    Instrument("va_r", "voltage", "V", noise=2.5),
    Instrument("n", "speed", "rev/s", noise=0.005),
    Instrument("n_r", "speed", "rev/s", noise=0.005),
)


class Recordable(Protocol):
    """Anything with sample times and the true signals the instruments read, by name:
    a :class:`~dpfdi.plant.response.Response`."""

    @property
    def time(self) -> np.ndarray:
        """Sample times [s]."""

    def __getitem__(self, name: str) -> np.ndarray:
        """The true signal ``name`` at the sample times."""


def measure(
    run: Recordable,
    faults: Iterable[Fault] = (),
    *,
    instruments: Sequence[Instrument] = DEFAULT_INSTRUMENTS,
    seed: int = 0,
) -> pd.DataFrame:
    """Read the plant run with the instruments and apply the faults.

    Returns a table with a ``time`` column and one column per instrument.

    >>> from dpfdi.plant import StepTest, simulate
    >>> table = measure(simulate(StepTest(), 10.0), seed=1)
    >>> list(table.columns) == list(COLUMNS)
    True
    """
    rng = np.random.default_rng(seed)
    names = [instrument.name for instrument in instruments]
    table = pd.DataFrame({"time": run.time})
    for instrument in instruments:
        table[instrument.name] = instrument.read(run[instrument.signal], rng)
    for fault in faults:
        if fault.sensor not in names:
            raise ConfigError(
                f"fault on unknown sensor {fault.sensor!r}; expected one of {', '.join(names)}"
            )
        table[fault.sensor] = fault.apply(run.time, table[fault.sensor].to_numpy(), rng)
    return table
