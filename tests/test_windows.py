"""A frame's window evaluated alone, in a batch of windows, and a stream's last block.

The live supervisor evaluates each frame's window alone; a replay read ahead evaluates
many windows as one batch. Both must give each window's own numbers, for the thruster's
closed-form functions and for a configured plant whose spread is propagated
numerically (same noise draw for each window). A stream's stage 1 of the block that
just ended (:mod:`dpfdi.detect.last_block`) must give the record-wide functions' numbers.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dpfdi.configuration import THRUSTER, example_text, load_config
from dpfdi.detect.block_noise import (
    NoiseWeights,
    covariance_root,
    covariance_rows,
    gradient_means,
    parameter_filter,
    predict,
)
from dpfdi.detect.last_block import filter_step, last_gradient_mean, last_row, predict_last
from dpfdi.filters import GaussianSmoother, _edge_index
from dpfdi.identify import IdentifiedModel, identify
from dpfdi.plant import StationKeeping, StepTest, simulate
from dpfdi.plant.pump import simulate_pump
from dpfdi.redundancy import System
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.sensors import measure
from dpfdi.sensors.pump import measure_pump
from dpfdi.supervisor.lookahead import frame_inputs

SMOOTHER = GaussianSmoother()
DELAY = 11
WINDOW = 10 + 2 * DELAY


def _convolved(signal: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    padded = signal[_edge_index(len(signal), SMOOTHER.margin)]
    return np.convolve(padded, kernel[::-1], mode="valid")


@given(st.integers(23, 300), st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None)
def test_any_signal_is_filtered_as_the_edge_padded_convolution(size: int, seed: int) -> None:
    """Short (matrix product) and long (convolution) signals, alone or as rows, to
    rounding; a reading missing from a short window reaches only its neighbours."""
    rng = np.random.default_rng(seed)
    signal = rng.standard_normal(size) * 10.0 ** rng.uniform(-3, 3)
    for got, kernel in ((SMOOTHER.smooth(signal), SMOOTHER.smoothing_kernel),
                        (SMOOTHER.derivative(signal), SMOOTHER.derivative_kernel)):
        want = _convolved(signal, kernel)
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    rows = np.stack([signal, -2.0 * signal[::-1]])
    assert np.allclose(SMOOTHER.smooth(rows)[1], SMOOTHER.smooth(-2.0 * signal[::-1]),
                       rtol=1e-12, atol=1e-12 * np.abs(signal).max())
    holed = signal.copy()
    holed[size // 2] = np.nan
    reached = np.isnan(SMOOTHER.smooth(holed))
    assert reached.sum() == min(size, size // 2 + SMOOTHER.margin + 1) - max(
        0, size // 2 - SMOOTHER.margin)


@pytest.fixture(scope="module")
def thruster() -> tuple[IdentifiedModel, np.ndarray, np.ndarray]:
    model = identify(measure(simulate(StepTest(), 300.0), seed=1), THRUSTER)
    table = measure(simulate(StationKeeping(), 120.0), seed=3)
    data = table[list(THRUSTER.instruments)].to_numpy(float)
    return model, table["time"].to_numpy(float), data


@pytest.fixture(scope="module")
def pump() -> tuple[System, IdentifiedModel, np.ndarray, np.ndarray]:
    from pathlib import Path
    from tempfile import TemporaryDirectory

    with TemporaryDirectory() as folder:
        path = Path(folder) / "pump.toml"
        path.write_text(example_text("pump"), encoding="utf-8")
        system = load_config(path).system()
    model = identify(measure_pump(simulate_pump(600.0), seed=1), system)
    table = measure_pump(simulate_pump(60.0), seed=4)
    data = table[list(system.instruments)].to_numpy(float)
    return system, model, table["time"].to_numpy(float), data


def _windows(count: int) -> np.ndarray:
    starts = 37 + 10 * np.arange(count)
    return starts[:, None] + np.arange(WINDOW)[None, :]


def _assert_batch_is_each_alone(times: np.ndarray, data: np.ndarray, model: IdentifiedModel,
                                system: System) -> None:
    layout = _windows(12)
    pairs = [(i, j) for i in range(len(system.groups)) for j in range(i + 1, len(system.groups))]
    batch = frame_inputs(times[layout], data[layout], model, system, pairs, DELAY)
    for k, window in enumerate(layout):
        alone = frame_inputs(times[window], data[window], model, system, pairs, DELAY)
        part = batch.piece(10 * k, 10 * (k + 1))
        assert np.array_equal(part.times, alone.times)
        assert np.allclose(part.values, alone.values, rtol=1e-12, atol=1e-9)
        for pair, (z, ok, weights) in alone.pairs.items():
            got_z, got_ok, got_weights = part.pairs[pair]
            assert np.allclose(got_z, z, rtol=1e-12, atol=1e-12)
            assert np.array_equal(got_ok, ok)
            if weights is None:
                assert got_weights is None
                continue
            assert got_weights is not None
            for name in ("normaliser", "smooth", "cross", "derivative"):
                assert np.allclose(getattr(got_weights, name), getattr(weights, name),
                                   rtol=1e-12, atol=1e-12)
            assert weights.gradient is not None and got_weights.gradient is not None
            assert np.allclose(got_weights.gradient, weights.gradient, rtol=1e-12, atol=1e-9)


def test_a_batch_of_thruster_windows_gives_each_window_alone(
    thruster: tuple[IdentifiedModel, np.ndarray, np.ndarray],
) -> None:
    model, times, data = thruster
    _assert_batch_is_each_alone(times, data, model, THRUSTER)
    holed = data.copy()
    holed[60, 2] = holed[95, 0] = np.nan  # missing readings: the groups that read them
    _assert_batch_is_each_alone(times, holed, model, THRUSTER)


def test_a_batch_of_configured_pump_windows_gives_each_window_alone(
    pump: tuple[System, IdentifiedModel, np.ndarray, np.ndarray],
) -> None:
    """Expression functions, their spread propagated numerically: the same noise draw."""
    system, model, times, data = pump
    _assert_batch_is_each_alone(times, data, model, system)


def test_the_groups_of_a_stacked_function_are_evaluated_as_each_alone(
    thruster: tuple[IdentifiedModel, np.ndarray, np.ndarray],
) -> None:
    model, times, data = thruster
    table = {"time": times, **{d: data[:, k] for k, d in enumerate(THRUSTER.instruments)}}
    together = evaluate_groups(table, model, THRUSTER)
    for k, group in enumerate(THRUSTER.groups):
        alone = System(THRUSTER.name, THRUSTER.functions, (group,))
        one = evaluate_groups(table, model, alone)
        assert np.allclose(together.values[k], one.values[0], rtol=1e-12)
        assert np.allclose(together.variances[k], one.variances[0], rtol=1e-12)


@given(st.integers(0, 2**32 - 1), st.booleans())
@settings(max_examples=40, deadline=None)
def test_a_streams_last_block_is_the_record_wide_stage_one(seed: int, gradient: bool) -> None:
    rng = np.random.default_rng(seed)
    block, order, samples, parameters = 10, 8, 150, 3
    arrays = rng.uniform(0.2, 3.0, (4, samples))
    grad = rng.standard_normal((samples, parameters)) if gradient else None
    covariance = np.diag(rng.uniform(0.1, 2.0, parameters)) if gradient else None
    weights = NoiseWeights(*arrays, SMOOTHER, grad, covariance)
    rows = covariance_rows(weights, block, order)
    assert np.allclose(last_row(arrays, SMOOTHER, block, order), rows[-1], rtol=1e-10)
    means = rng.standard_normal(len(rows))
    extra = gradient_means(weights, block)
    stages, regressors = predict(rows, means, order, extra)
    stage, regressor = predict_last(rows[-order - 1 :], means[-order - 1 :], order,
                                    None if extra is None else extra[-order - 1 :])
    assert np.isclose(stage, stages[-1], rtol=1e-9)
    if grad is None:
        assert regressor is None and regressors is None
        return
    assert extra is not None and regressors is not None and regressor is not None
    assert np.allclose(last_gradient_mean(arrays[0], grad, block), extra[-1], rtol=1e-12)
    assert np.allclose(regressor, regressors[-1], rtol=1e-9)
    root = covariance_root(covariance)
    innovations, information, vector = parameter_filter(stages[order:], regressors[order:],
                                                        root)
    step_information = step_vector = None
    for value, row in zip(stages[order:], regressors[order:], strict=True):
        innovation, step_information, step_vector = filter_step(
            float(value), row @ root, step_information, step_vector)
    assert np.isclose(innovation, innovations[-1], rtol=1e-9)
    assert np.allclose(step_information, information, rtol=1e-12)
    assert np.allclose(step_vector, vector, rtol=1e-12)
