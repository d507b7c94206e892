"""The readings of a DP vessel's thrusters: one table, columns prefixed by thruster."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from dpfdi.sensors.faults import Fault
from dpfdi.sensors.instruments import COLUMNS, measure

if TYPE_CHECKING:
    from dpfdi.plant.response import Response
    from dpfdi.plant.vessel import VesselSetup

__all__ = ["measure_vessel"]


def measure_vessel(
    run: Response[VesselSetup],
    faults_by_thruster: Mapping[int | str, Iterable[Fault]] | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Instrument readings of every thruster in one table, columns ``T1.sp_q`` …

    Each thruster is read by :func:`~dpfdi.sensors.instruments.measure` with its own
    noise stream derived from ``seed``; ``faults_by_thruster`` maps names or indices
    to the faults of that thruster's instruments.

    >>> from dpfdi.plant.vessel import simulate_vessel
    >>> table = measure_vessel(simulate_vessel(10.0, "calm", seed=1), seed=2)
    >>> list(table.columns[:4]), len(table)
    (['time', 'T1.sp_q', 'T1.ia', 'T1.ia_r'], 100)
    """
    from dpfdi.plant.vessel import thruster_response

    layout = run.parameters.layout
    faults: dict[int, list[Fault]] = {}
    for key, items in (faults_by_thruster or {}).items():
        faults.setdefault(layout.index(key), []).extend(items)
    columns: dict[str, np.ndarray] = {"time": run.time}
    for k, name in enumerate(layout.names):
        stream = int(np.random.SeedSequence([seed, k]).generate_state(1)[0])
        readings = measure(thruster_response(run, k), faults.get(k, []), seed=stream)
        for column in COLUMNS[1:]:
            columns[f"{name}.{column}"] = readings[column].to_numpy()
    return pd.DataFrame(columns)
