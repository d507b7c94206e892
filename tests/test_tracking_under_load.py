"""Tracking under an unmeasured load: block means, the common equation error, the deadband.

The acceptance figures (a rough hour of the vessel without any alarm, fouling still
reported) are in tests/test_station_keeping.py; here the parts, each on its own.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pandas as pd
import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.errors import ConfigError
from dpfdi.identify import IdentifiedModel
from dpfdi.identify.online import OnlineIdentifier
from dpfdi.identify.process_change import ProcessChangeDetector
from dpfdi.identify.recursive import RecursiveLeastSquares
from dpfdi.plant import StationKeeping, simulate
from dpfdi.plant.inflow import Inflow
from dpfdi.sensors import measure
from dpfdi.supervisor.options import LOAD_BLOCK, TrackingOptions
from dpfdi.supervisor.tracking import Tracker


@pytest.fixture(scope="module")
def at_sea() -> pd.DataFrame:
    run = simulate(StationKeeping(seed=4), 900.0, inflow=Inflow.level("rough", seed=4))
    return measure(run, seed=4)


def twin_equations(rng: np.random.Generator, common: float) -> tuple[np.ndarray, ...]:
    """Two sets of equations y = X·(2, -1) with their own noise and an error both share."""
    x = np.column_stack([np.ones(50), rng.uniform(-1.0, 1.0, 50)])
    shared = common * rng.standard_normal(50)
    y = x @ np.array([2.0, -1.0]) + shared + 0.1 * rng.standard_normal(50)
    y_twin = x @ np.array([2.0, -1.0]) + shared + 0.1 * rng.standard_normal(50)
    return x, y, x, y_twin


def test_the_common_error_is_learnt_from_the_mean_residual_and_widens_the_covariance() -> None:
    covariances, levels = {}, {}
    for common_error in (False, True):
        rls = RecursiveLeastSquares(np.zeros(2), 1e4 * np.eye(2), noise_variance=0.005,
                                    common_error=common_error, gate=None)
        rng = np.random.default_rng(3)
        for _ in range(40):
            rls.update(*twin_equations(rng, common=1.0))
        covariances[common_error], levels[common_error] = rls.covariance, rls
    # The difference of the sets does not see the shared error; their mean does.
    assert levels[False].noise_variance == pytest.approx(0.005, rel=0.3)
    assert levels[True].noise_variance == pytest.approx(1.0, rel=0.3)
    assert levels[True].twin_noise_variance == pytest.approx(0.005, rel=0.3)
    assert np.all(np.diag(covariances[True]) > 50.0 * np.diag(covariances[False]))


def test_an_old_state_without_the_common_level_still_restores() -> None:
    rls = RecursiveLeastSquares(np.zeros(2), np.eye(2), noise_variance=0.01, common_error=True)
    rls.update(*twin_equations(np.random.default_rng(1), common=0.0))
    state = json.loads(json.dumps(rls.get_state()))
    del state["common"]
    again = RecursiveLeastSquares(np.zeros(2), np.eye(2), noise_variance=0.01, common_error=True)
    again.set_state(state)
    assert again.noise_variance == pytest.approx(again.twin_noise_variance)
    np.testing.assert_allclose(again.theta, rls.theta)


def test_block_means_learn_one_equation_per_block_and_skip_only_a_block_mostly_missing(
    model: IdentifiedModel, at_sea: pd.DataFrame
) -> None:
    online = OnlineIdentifier(THRUSTER, model, frame=60.0, means=True)
    part = at_sea.iloc[:6100].copy()
    online.update(part)
    # 6100 samples less the filters' margins: ten blocks of 600, one equation each per set.
    assert online.estimator.rows == 10
    gappy = OnlineIdentifier(THRUSTER, model, frame=60.0, means=True)
    part.loc[620:1000, "n"] = np.nan  # most of the second block
    part.loc[1300:1400, "ia"] = np.nan  # a sixth of the third
    gappy.update(part)
    assert gappy.estimator.rows == 9


def test_a_tracker_at_sea_learns_blocks_and_at_the_quay_every_sample(
    model: IdentifiedModel, at_sea: pd.DataFrame
) -> None:
    sea = Tracker(THRUSTER, model, TrackingOptions(), unmeasured_load=True)
    quay = Tracker(THRUSTER, model, TrackingOptions())
    chosen = Tracker(THRUSTER, model, TrackingOptions(block=30.0))
    assert sea.detector.identifier.means and not quay.detector.identifier.means
    assert sea.detector.identifier.frame_samples == round(LOAD_BLOCK * model.sample_rate)
    assert chosen.detector.identifier.frame_samples == 300
    columns = [c for c in at_sea.columns if c != "time"]
    for row in at_sea.iloc[:3000].itertuples(index=False):
        reading: dict[str, Any] = dict(zip(columns, row[1:], strict=True))
        sea.push(row[0], reading, suspected=False)
        quay.push(row[0], reading, suspected=False)
    assert sea.detector.identifier.estimator.rows == 4  # 300 s of 60 s blocks, less a margin
    assert quay.detector.identifier.estimator.rows > 2000


@pytest.mark.parametrize("block", [-1.0, float("nan"), 4000.0])
def test_a_bad_block_is_refused(block: float) -> None:
    with pytest.raises(ConfigError, match="block"):
        TrackingOptions(block=block)


class Scripted(ProcessChangeDetector):
    """The detector with its statistics read from a script instead of the estimate."""

    script: list[float] = []

    @property
    def statistics(self) -> dict[str, float]:
        return {"active": 0.0, "reactive": self.script.pop(0)}


def test_a_standing_change_ends_only_inside_the_deadband(
    model: IdentifiedModel, at_sea: pd.DataFrame
) -> None:
    detector = Scripted(model, THRUSTER, persistence=20.0)
    threshold, clear = detector.thresholds["reactive"], detector.clear_levels["reactive"]
    assert 0.0 < clear < threshold
    between = (threshold + clear) / 2.0
    # Above for the persistence, then between the levels (standing), a suspected sensor
    # fault (standing still), then inside the deadband (ended).
    detector.script = [threshold + 1.0] * 4 + [between] * 3 + [between, clear / 2.0]
    chunks = [at_sea.iloc[k * 100:(k + 1) * 100] for k in range(10)]
    found = [detector.update(chunks[k]) for k in range(7)]
    assert found[:2] == [None, None] and all(f is not None for f in found[3:7])
    assert {f.function for f in found[3:7] if f is not None} == {"reactive"}
    assert detector.update(chunks[7], sensor_fault_suspected=True) is None
    assert detector.update(chunks[8]) is not None  # still standing after the suspicion
    assert detector.update(chunks[9]) is None
    state = detector.get_state()
    assert state["standing"] is None
