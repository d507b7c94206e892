"""The isolated sensor's fault type and size, from the supervisor's recent history."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.system import System
from dpfdi.rules.fault_identification import FaultEstimate, identify_fault
from dpfdi.supervisor.monitor import Monitor

__all__ = ["estimate_fault"]

#: Fewest readings of the device and its twin an estimate is made from.
MINIMUM_SAMPLES = 20


def estimate_fault(
    device: str,
    system: System,
    model: IdentifiedModel | None,
    monitor: Monitor | None,
    history: Iterable[tuple[float, tuple[float, ...]]],
    columns: Sequence[str],
    detected_at: float | None,
) -> FaultEstimate | None:
    """Fit the fault models to ``device`` minus its twin over ``history`` (rows of
    ``columns``); ``None`` without a twin, a model, a detection time or enough data."""
    rows = list(history)
    twin = system.twins.get(device)
    if twin is None or model is None or detected_at is None or len(rows) < MINIMUM_SAMPLES:
        return None
    times = np.array([t for t, _ in rows])
    data = np.array([v for _, v in rows])
    x = data[:, list(columns).index(device)]
    y = data[:, list(columns).index(twin)]
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < MINIMUM_SAMPLES:
        return None
    start = int(np.searchsorted(times[ok], detected_at))
    frozen = monitor.frozen.get(device) if monitor is not None else None
    frozen_index = None if frozen is None else int(np.searchsorted(times[ok], frozen))
    return identify_fault(times[ok], x[ok], y[ok], model.noise[device], model.noise[twin], start,
                          frozen_index=frozen_index, detected_index=int(ok.sum()) - 1)
