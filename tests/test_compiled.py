"""The compiled steps on line give numpy's numbers.

A live frame evaluates the thruster's functions, and a stream steps a block, by the
compiled steps of :mod:`dpfdi.redundancy.compiled` and :mod:`dpfdi.detect.compiled`;
replays and the batch diagnosis compute the same quantities in numpy. For any window
and parameters they must agree to rounding, and a window the compiled frame cannot take
(a missing reading, too short) must go the numpy way.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dpfdi.detect.glr import DriftGlr
from dpfdi.filters import GaussianSmoother
from dpfdi.redundancy.functions import ThrusterActive, ThrusterReactive

SMOOTHER = GaussianSmoother()


def _numpy_way(function, inputs, theta, noise):  # type: ignore[no-untyped-def]
    constant, regressors = function.terms(inputs, SMOOTHER)
    variance, response = function.noise_response(inputs, theta, noise, SMOOTHER)
    return constant, regressors, variance, response


def _assert_same(compiled, expected) -> None:  # type: ignore[no-untyped-def]
    for got, want in zip(compiled[:3], expected[:3], strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-9 * np.abs(want).max())
    assert set(compiled[3]) == set(expected[3])
    for source, (a, b) in expected[3].items():
        np.testing.assert_allclose(compiled[3][source][0], a, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(compiled[3][source][1], b, rtol=1e-12, atol=1e-300)


@settings(max_examples=40, deadline=None)
@given(samples=st.integers(23, 96), seed=st.integers(0, 2**32 - 1),
       astern=st.booleans())
def test_a_frames_functions_compiled_are_numpys(samples: int, seed: int, astern: bool) -> None:
    rng = np.random.default_rng(seed)
    speed = rng.normal(1.5, 0.8, (2, samples)) * (-1.0 if astern else 1.0)
    speed[:, samples // 2 :] *= rng.choice([-1.0, 1.0])  # through zero now and then
    current = rng.uniform(100.0, 2000.0, (2, samples))
    voltage = rng.uniform(50.0, 700.0, (2, samples))
    theta_r = rng.uniform(0.1, 5.0, 4) * np.array([50.0, 1.0, 200.0, 150.0])
    reactive, active = ThrusterReactive(), ThrusterActive()
    noise_r = {"speed": rng.uniform(1e-3, 1e-2, (2, 1))}
    _assert_same(reactive.terms_and_noise({"speed": speed}, theta_r, noise_r, SMOOTHER),
                 _numpy_way(reactive, {"speed": speed}, theta_r, noise_r))
    inputs = {"current": current, "voltage": voltage}
    theta_a = rng.uniform(1e-3, 0.05, 1)
    noise_a = {"current": rng.uniform(1.0, 10.0, (2, 1)),
               "voltage": rng.uniform(0.5, 5.0, (2, 1))}
    _assert_same(active.terms_and_noise(inputs, theta_a, noise_a, SMOOTHER),
                 _numpy_way(active, inputs, theta_a, noise_a))


@pytest.mark.parametrize("window", ["missing", "alone", "record", "one level"])
def test_a_window_the_compiled_frame_cannot_take_goes_numpys_way(window: str) -> None:
    """A missing reading (NaN reaches only the kernel's neighbours by convolution), one
    group's window unstacked, a record too long for the matrices, one noise level for two
    groups (broadcast): numpy's very numbers."""
    rng = np.random.default_rng(3)
    shape = {"missing": (2, 40), "alone": (40,), "record": (2, 600), "one level": (2, 40)}
    speed = rng.normal(1.0, 0.5, shape[window])
    if window == "missing":
        speed[0, 7] = np.nan
    theta = np.array([60.0, 2.0, 300.0, 250.0])
    noise = {"speed": 5e-3 if window in ("alone", "one level") else np.full((2, 1), 5e-3)}
    function = ThrusterReactive()
    got = function.terms_and_noise({"speed": speed}, theta, noise, SMOOTHER)
    want = _numpy_way(function, {"speed": speed}, theta, noise)
    for a, b in zip(got[:3], want[:3], strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_compiled_drift_update_follows_the_batch_run() -> None:
    rng = np.random.default_rng(11)
    values = rng.normal(size=600) + np.linspace(0.0, 2.0, 600)
    stepped = DriftGlr(12.0)
    statistics = []
    for value in values:
        stepped.update(value)
        statistics.append(stepped.statistic)
    batch = DriftGlr(12.0).run(values)
    # Lengths below the shortest drift read 0 in both.
    np.testing.assert_allclose(statistics, batch, rtol=1e-9, atol=1e-12)
