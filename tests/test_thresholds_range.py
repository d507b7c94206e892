"""Thresholds exist for every reachable false-alarm target (beyond the Brook–Evans table)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpfdi.detect.calibration import siegmund_log_run_length
from dpfdi.detect.cusum import DESIGN_SHIFTS, MeanCusum, _run_length_curve, component_threshold


@pytest.mark.parametrize("shift", DESIGN_SHIFTS)
def test_component_thresholds_grow_with_any_target(shift: float) -> None:
    reference = shift / 2.0
    _, logs = _run_length_curve(reference)
    targets = np.linspace(2.0, 120.0, 300)  # up to ARL0 = e^120, far beyond the table's e^31
    thresholds = [component_threshold(math.exp(t), reference) for t in targets]
    assert all(math.isfinite(h) for h in thresholds)
    assert np.all(np.diff(thresholds) >= 0.0)
    assert targets[-1] > logs[-1]


def test_far_thresholds_follow_siegmunds_slope() -> None:
    # log ARL0 grows by 2k per unit of threshold far out; Siegmund's formula agrees with
    # Brook–Evans to a constant where the quadrature is accurate.
    h1 = component_threshold(math.exp(60.0), 1.0)
    h2 = component_threshold(math.exp(70.0), 1.0)
    assert h2 - h1 == pytest.approx(10.0 / 2.0, rel=1e-6)
    thresholds, logs = _run_length_curve(1.0)
    middle = (logs > 8) & (logs < 20)
    offsets = [log - siegmund_log_run_length(h, 1.0) for h, log in
               zip(thresholds[middle], logs[middle], strict=True)]
    assert max(offsets) - min(offsets) < 0.05


def test_the_vessel_replays_target_has_a_mean_test() -> None:
    # The one-sided components of a four-thruster identification from station keeping were
    # asked for ARL0 1.52e15 and 3.37e14, beyond the table: both now get a test.
    for component in (1.52e15, 3.37e14):
        test = MeanCusum(component)
        assert np.all(np.isfinite(test.limits)) and test.threshold == 1.0
    union = MeanCusum.for_run_length(1e16)
    assert union.limits[0] > MeanCusum.for_run_length(1e12).limits[0]
