"""The instruments of the pump of ``configs/pump.toml`` and its recording."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import pandas as pd

from dpfdi.sensors.faults import Fault
from dpfdi.sensors.instruments import Instrument, measure

if TYPE_CHECKING:
    from dpfdi.plant.pump import PumpParameters
    from dpfdi.plant.response import Response

__all__ = ["PUMP_INSTRUMENTS", "measure_pump"]


#: The pump's instruments, as declared in ``configs/pump.toml``: t1 and t2 are twins.
PUMP_INSTRUMENTS: tuple[Instrument, ...] = (
    Instrument("i", "current", "A", noise=0.5),
    Instrument("u", "voltage", "V", noise=1.0),
    Instrument("q", "flow", "m³/s", noise=0.0002),
    Instrument("p", "pressure", "Pa", noise=300.0),
    Instrument("t1", "temperature", "°C", noise=0.3),
    Instrument("t2", "temperature", "°C", noise=0.3),
)


def measure_pump(
    run: Response[PumpParameters],
    faults: Iterable[Fault] = (),
    *,
    instruments: Sequence[Instrument] = PUMP_INSTRUMENTS,
    seed: int = 0,
) -> pd.DataFrame:
    """Read the pump run with its instruments, apply the faults.

    Returns a table with a ``time`` column and one column per instrument, as
    :func:`dpfdi.sensors.measure` does for the thruster.

    >>> from dpfdi.plant.pump import simulate_pump
    >>> from dpfdi.sensors import Bias
    >>> table = measure_pump(simulate_pump(10.0), [Bias("t1", start=5.0, size=5.0)], seed=1)
    >>> list(table.columns)
    ['time', 'i', 'u', 'q', 'p', 't1', 't2']
    >>> bool(abs((table.t1 - table.t2)[table.time >= 5.0].mean() - 5.0) < 0.3)
    True
    """
    return measure(run, faults, instruments=instruments, seed=seed)
