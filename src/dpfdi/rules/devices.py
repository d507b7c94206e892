"""Physical redundancy: compare each device of the faulty group with its twin."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from dpfdi.detect.tolerance import WindowTest, WindowVerdict

if TYPE_CHECKING:
    from dpfdi.identify.model import IdentifiedModel

__all__ = ["TwinComparison", "compare_twins"]


@dataclass(frozen=True)
class TwinComparison:
    """Window test of one device against its twin at every sample."""

    device: str
    twin: str
    verdict: WindowVerdict


def compare_twins(
    table: pd.DataFrame,
    model: IdentifiedModel,
    devices: Sequence[str],
    twins: Mapping[str, str],
    test: WindowTest | None = None,
) -> list[TwinComparison]:
    """Test ``device - twin`` (normalised by their noise) for each device."""
    test = test or WindowTest()
    comparisons = []
    for device in devices:
        twin = twins[device]
        spread = np.hypot(model.noise[device], model.noise[twin])
        difference = (table[device].to_numpy(float) - table[twin].to_numpy(float)) / max(
            spread, 1e-12
        )
        calibration = model.pair(device, twin)
        verdict = test.evaluate(
            difference, model.sample_rate, correlation_time=calibration.correlation_time
        )
        comparisons.append(TwinComparison(device, twin, verdict))
    return comparisons
