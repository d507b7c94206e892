"""Device-level evidence: each device against its twin, and the freeze test."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from dpfdi.detect.base import first_alarm
from dpfdi.detect.freeze import FreezeTest, freeze_repeats
from dpfdi.redundancy.residuals import twin_spread
from dpfdi.rules.sequential import ResidualVerdict, test_residual

if TYPE_CHECKING:
    from dpfdi.identify.model import IdentifiedModel

__all__ = ["compare_twins", "freeze_alarms", "twin_difference"]


def twin_difference(
    table: pd.DataFrame, model: IdentifiedModel, device: str, twin: str
) -> np.ndarray:
    """``(x_device - x_twin) / sqrt(sigma_device² + sigma_twin²)``: unit variance when live."""
    spread = twin_spread(model.noise, device, twin)
    return (table[device].to_numpy(float) - table[twin].to_numpy(float)) / spread


def compare_twins(
    table: pd.DataFrame,
    model: IdentifiedModel,
    devices: Sequence[str],
    twins: Mapping[str, str],
    run_length: float,
) -> dict[str, ResidualVerdict]:
    """Sequential tests of each device's difference with its twin."""
    verdicts = {}
    valid = np.ones(len(table), dtype=bool)
    for device in devices:
        twin = twins.get(device)
        if twin is None:
            continue
        difference = twin_difference(table, model, device, twin)
        whitener = model.pair(device, twin).whitener
        verdicts[device] = test_residual(difference, valid, whitener, run_length)
    return verdicts


def freeze_alarms(
    table: pd.DataFrame, model: IdentifiedModel, devices: Sequence[str], run_length: float
) -> dict[str, int]:
    """Index of the first freeze alarm of each device that froze."""
    alarms = {}
    for device in devices:
        probability = model.repeat_probability.get(device, 0.0)
        test = FreezeTest(freeze_repeats(run_length, probability))
        index = first_alarm(test.run(table[device].to_numpy(float)), test.threshold)
        if index is not None:
            alarms[device] = index
    return alarms
