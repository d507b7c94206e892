"""Sequential tests: theory against simulation, batch against streaming, calibration."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from dpfdi.detect import (
    DetectionSettings,
    DriftGlr,
    FreezeTest,
    MeanCusum,
    RangeCheck,
    VarianceCusum,
    Whitener,
    cusum_run_length,
    first_alarm,
)
from dpfdi.detect.base import SequentialTest
from dpfdi.detect.calibration import TESTS, measure_run_length, threshold_for
from dpfdi.detect.cusum import one_sided_cusum
from dpfdi.detect.freeze import repeat_probability

RNG = np.random.default_rng(12)
NOISE = RNG.standard_normal(3000)


class OneSided(VarianceCusum):
    """A single one-sided CUSUM of the mean, to check simulation against Brook–Evans."""

    def run(self, values: np.ndarray) -> np.ndarray:
        out = one_sided_cusum(values, 0.5, self._state)
        self._state = float(out[-1])
        return out


def test_brook_evans_matches_simulation_of_a_one_sided_cusum() -> None:
    theory = cusum_run_length(3.0, 0.5)
    simulated, alarms = measure_run_length(OneSided, 3.0, 400_000, 3)
    assert alarms > 1000
    assert simulated == pytest.approx(theory, rel=0.1)


def test_brook_evans_gives_the_delay_under_a_shift() -> None:
    # Zero-start delay of k = 0.5, h = 5 for a 1-sigma shift is about 10.4 samples (tables).
    assert cusum_run_length(5.0, 0.5, shift=1.0) == pytest.approx(10.4, abs=0.3)


@pytest.mark.parametrize(
    "make",
    [
        lambda: MeanCusum(1e4),
        lambda: VarianceCusum(12.0),
        lambda: DriftGlr(9.0, window=40),
        lambda: FreezeTest(5, 0.0),
        lambda: RangeCheck(-2.0, 2.0),
    ],
)
def test_vectorised_run_equals_sample_by_sample_updates(make: object) -> None:
    values = np.concatenate([NOISE[:1500], NOISE[1500:] + 0.8])
    values[2000:2010] = values[1999]
    batch = make()  # type: ignore[operator]
    whole = np.concatenate([batch.run(values[:700]), batch.run(values[700:])])
    stream = make()  # type: ignore[operator]
    one_by_one = np.array([(stream.update(float(v)), stream.statistic)[1] for v in values])
    assert np.allclose(whole, one_by_one)


def test_each_design_shift_gets_the_same_share_of_the_false_alarm_budget() -> None:
    test = MeanCusum(5e4)
    for reference, limit in zip(test.references, test.limits, strict=True):
        assert cusum_run_length(float(limit), float(reference)) == pytest.approx(5e4, rel=1e-2)
    assert np.all(np.diff(test.limits) < 0)  # larger shifts need lower thresholds


def test_parallel_cusum_detects_a_shift_and_reports_its_direction() -> None:
    test = MeanCusum.for_run_length(1e4)
    values = np.concatenate([NOISE[:500], NOISE[500:800] - 2.0])
    index = first_alarm(test.run(values), test.threshold)
    assert index is not None and 500 <= index < 515
    assert test.direction == -1


def test_calibrated_threshold_gives_its_target_run_length() -> None:
    for name, target in (("mean", 2000.0), ("variance", 2000.0)):
        factory = TESTS[name][0]
        measured, alarms = measure_run_length(factory, threshold_for(name, target), 2_000_000, 5)
        assert alarms > 300
        assert measured == pytest.approx(target, rel=0.25), name


def test_thresholds_grow_with_the_target_run_length() -> None:
    for name in ("mean", "variance", "drift"):
        assert threshold_for(name, 1e8) > threshold_for(name, 1e5) > threshold_for(name, 1e3)


def test_drift_glr_estimates_rate_and_start() -> None:
    test = DriftGlr(threshold=1e9, window=120)
    ramp = np.concatenate([np.zeros(200), 0.1 * np.arange(1, 61)]) + 0.1 * NOISE[:260]
    for value in ramp:
        test.update(float(value))
    # The start is searched on a geometric grid of lengths (steps of about 20 %).
    assert test.rate == pytest.approx(0.1, rel=0.2)
    assert abs(test.length - 60) <= 15


def test_freeze_test_needs_more_repeats_for_a_coarsely_quantised_sensor() -> None:
    assert repeat_probability(1.0, 0.0) == 0.0
    fine = FreezeTest.for_run_length(1e9, noise=1.0, quantum=0.01)
    coarse = FreezeTest.for_run_length(1e9, noise=1.0, quantum=1.0)
    assert coarse.repeats > fine.repeats >= 5
    p = repeat_probability(1.0, 1.0)
    assert p**coarse.repeats * 1e9 < 1.0
    with pytest.raises(ValueError, match="cannot be tested"):
        FreezeTest.for_run_length(1e9, noise=0.0, quantum=1.0)


def test_range_check_flags_values_outside_and_non_finite() -> None:
    check = RangeCheck(0.0, 10.0)
    assert check.run(np.array([5.0, 11.0, np.nan, -1.0])).tolist() == [0.0, 1.0, 1.0, 1.0]
    with pytest.raises(ValueError):
        RangeCheck(1.0, 1.0)


def test_whitener_removes_block_correlation_and_keeps_unit_variance() -> None:
    rng = np.random.default_rng(4)
    ar = np.zeros(200_000)
    shocks = rng.standard_normal(ar.size)
    for k in range(1, ar.size):
        ar[k] = 0.95 * ar[k - 1] + shocks[k]
    ar /= ar.std()
    whitener = Whitener.fit(ar, correlation_time=(1 + 0.95) / (1 - 0.95))
    _, e = whitener.transform(ar)
    e = e[np.isfinite(e)]
    assert np.std(e) == pytest.approx(1.0, rel=0.05)
    assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) < 0.05


def test_default_target_keeps_a_thruster_below_one_false_alarm_per_30_days() -> None:
    settings = DetectionSettings()
    tests = 6 * 3 + 6
    per_test = settings.test_run_length(tests, 10.0)
    system_rate = tests / per_test * 10.0  # false alarms per second
    assert 1.0 / system_rate >= 30 * 86_400
    assert math.isclose(1.0 / system_rate, settings.false_alarm_interval)


@pytest.mark.parametrize("factory", [lambda: MeanCusum.for_run_length(1e4),
                                     lambda: VarianceCusum.for_run_length(1e4),
                                     lambda: DriftGlr.for_run_length(1e4),
                                     lambda: FreezeTest(repeats=5)])
def test_a_copy_runs_as_the_test_restored_from_its_state_and_leaves_it_alone(
    factory: Callable[[], SequentialTest],
) -> None:
    rng = np.random.default_rng(4)
    test = factory()
    for value in rng.normal(0.3, 1.0, 150).round(1):  # repeated values for the freeze test
        test.update(float(value))
    before = test.get_state()
    restored = factory()
    restored.set_state(before)
    later = rng.normal(0.5, 1.0, 200)
    np.testing.assert_allclose(test.copy().run(later), restored.run(later), rtol=1e-12,
                               atol=1e-12)
    assert test.get_state() == before
