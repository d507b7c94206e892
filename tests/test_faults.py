"""Sensor faults follow eqs. (1)–(4), compose, and change readings only."""

from __future__ import annotations

import numpy as np
import pytest

from dpfdi.errors import ConfigError
from dpfdi.plant import StepTest, simulate
from dpfdi.sensors import Bias, Drift, Gain, Precision, Stuck, measure, parse_fault

TIME = np.arange(0.0, 10.0, 0.1)
SIGNAL = np.linspace(1.0, 2.0, TIME.size)


def apply(fault: object) -> np.ndarray:
    return fault.apply(TIME, SIGNAL, np.random.default_rng(0))  # type: ignore[attr-defined]


def test_bias_adds_a_constant_from_its_start() -> None:
    out = apply(Bias("ia", start=5.0, size=3.0))
    assert np.allclose(out[TIME < 5.0], SIGNAL[TIME < 5.0])
    assert np.allclose(out[TIME >= 5.0], SIGNAL[TIME >= 5.0] + 3.0)


def test_drift_grows_linearly_from_its_start() -> None:
    out = apply(Drift("n", start=2.0, rate=0.5))
    active = TIME >= 2.0
    assert np.allclose(out[active] - SIGNAL[active], 0.5 * (TIME[active] - 2.0))


def test_precision_degradation_adds_zero_mean_noise_of_the_given_spread() -> None:
    long_time = np.arange(0.0, 1000.0, 0.1)
    out = Precision("va", start=0.0, sigma=2.0).apply(
        long_time, np.zeros_like(long_time), np.random.default_rng(1)
    )
    assert abs(out.mean()) < 0.1 and out.std() == pytest.approx(2.0, rel=0.05)


def test_gain_multiplies_and_ends_when_told() -> None:
    out = apply(Gain("va", start=1.0, end=3.0, factor=1.2))
    active = (TIME >= 1.0) & (TIME < 3.0)
    assert np.allclose(out[active], 1.2 * SIGNAL[active])
    assert np.allclose(out[~active], SIGNAL[~active])


def test_stuck_freezes_at_the_last_reading_or_at_a_value() -> None:
    out = apply(Stuck("n_r", start=4.0))
    assert np.all(out[TIME >= 4.0] == SIGNAL[TIME < 4.0][-1])
    assert np.all(apply(Stuck("n_r", start=4.0, value=0.0))[TIME >= 4.0] == 0.0)


def test_faults_compose_in_order_on_one_sensor() -> None:
    run = simulate(StepTest(), 30.0)
    clean = measure(run, seed=3)
    both = measure(run, [Gain("ia", 10.0, factor=2.0), Bias("ia", 20.0, size=5.0)], seed=3)
    late = both["time"] >= 20.0
    assert np.allclose(both["ia"][late], 2.0 * clean["ia"][late] + 5.0)
    assert np.allclose(both["ia_r"], clean["ia_r"])  # the twin and the plant are untouched


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("ia_r:bias=200@60", Bias("ia_r", 60.0, None, size=200.0)),
        ("n:drift=0.002@30-300", Drift("n", 30.0, 300.0, rate=0.002)),
        ("va:precision=5@1", Precision("va", 1.0, None, sigma=5.0)),
        ("va_r:multiplicative=1.1@2", Gain("va_r", 2.0, None, factor=1.1)),
        ("n_r:stuck=0@5", Stuck("n_r", 5.0, None, value=0.0)),
    ],
)
def test_fault_specifications_parse(spec: str, expected: object) -> None:
    assert parse_fault(spec) == expected


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("ia_r:bias=200", "missing '@START'"),
        ("ia_r:bias@10", "needs a value"),
        ("ia_r:bias=x@10", "must be a number"),
        ("xx:bias=1@10", "unknown sensor"),
        ("ia:bias=1@20-10", "end must be after start"),
        ("ia:precision=-1@1", "must be positive"),
    ],
)
def test_bad_fault_specifications_are_refused_clearly(spec: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_fault(spec, ("ia", "ia_r"))
