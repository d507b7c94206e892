"""Stage 1 of the whitener: block-mean covariance from the noise sensitivities."""

from __future__ import annotations

import numpy as np
import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.detect import Whitener
from dpfdi.detect.block_noise import (
    NoiseWeights,
    covariance_root,
    covariance_rows,
    parameter_filter,
)
from dpfdi.filters import GaussianSmoother
from dpfdi.identify import identify
from dpfdi.plant import StationKeeping, StepTest, simulate
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.rules.residuals import normalised_pair
from dpfdi.rules.sequential import RESIDUAL_TESTS
from dpfdi.rules.sequential import test_residual as batch_tests
from dpfdi.sensors import measure
from dpfdi.supervisor.streams import ResidualStream

SMOOTHER = GaussianSmoother()
SAMPLES = 120_000


def _mixed_noise(
    seed: int, samples: int = SAMPLES
) -> tuple[np.ndarray, NoiseWeights, np.ndarray]:
    """White noise through g and g' with sensitivities that change over time, the
    derivative one changing sign (a shaft speed crossing zero); and the smooth share."""
    rng = np.random.default_rng(seed)
    t = np.arange(samples)
    a = 1.0 + 0.9 * np.sin(2 * np.pi * t / 6000.0)
    b = 3.0 * np.cos(2 * np.pi * t / 2500.0)
    e = rng.standard_normal(samples)
    residual = SMOOTHER.smooth(a * e) + SMOOTHER.derivative(b * e)
    normaliser = 1.0 / np.sqrt(SMOOTHER.propagate(a, b))
    weights = NoiseWeights(normaliser, a * a, a * b, b * b, SMOOTHER)
    share = a**2 * SMOOTHER.smoothing_gain
    return residual * normaliser, weights, share / (share + b**2 * SMOOTHER.derivative_gain)


def test_block_covariance_matches_the_simulated_block_means() -> None:
    block = 10
    samples = 401 * block  # the blocks tested, and the kernels' reach past the last
    rows = covariance_rows(_mixed_noise(0, samples)[1], block)
    means = np.array([_mixed_noise(seed, samples)[0][: 400 * block].reshape(-1, block).mean(axis=1)
                      for seed in range(300)])
    empirical = np.mean(means[:, 100:] ** 2, axis=0)
    lag1 = np.mean(means[:, 100:] * means[:, 99:-1], axis=0)
    assert np.mean(empirical / rows[100:400, 0]) == pytest.approx(1.0, abs=0.03)
    assert np.mean(lag1) == pytest.approx(np.mean(rows[100:400, 1]), abs=0.01)


def test_kernel_whitener_stays_white_at_every_mix_where_a_fixed_ar_model_does_not() -> None:
    z, weights, share = _mixed_noise(1)
    fit = slice(0, 30_000)
    kernels = Whitener.fit(z[fit], 5.0, noise="kernels", weights=weights.piece(0, 30_000),
                           exact=True)
    fixed = Whitener.fit(z[fit], 5.0)
    assert kernels.coefficients == () and kernels.innovation == 1.0
    _, e_kernels = kernels.transform(z, weights=weights)
    _, e_fixed = fixed.transform(z)
    block_share = share[: len(e_kernels) * kernels.block].reshape(-1, kernels.block).mean(axis=1)
    spreads = {"kernels": [], "fixed": []}
    for low, high in ((0.0, 0.2), (0.2, 0.5), (0.5, 0.8), (0.8, 1.0)):
        where = (block_share >= low) & (block_share < high)
        for name, e in (("kernels", e_kernels), ("fixed", e_fixed)):
            values = e[where & np.isfinite(e)]
            spreads[name].append(float(np.std(values)))
    assert all(abs(s - 1.0) < 0.04 for s in spreads["kernels"]), spreads
    assert max(abs(s - 1.0) for s in spreads["fixed"]) > 0.08, spreads
    finite = e_kernels[np.isfinite(e_kernels)]
    assert abs(np.corrcoef(finite[:-1], finite[1:])[0, 1]) < 0.03


def test_the_stream_gives_the_batch_numbers_with_kernel_weights() -> None:
    model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    run = simulate(StationKeeping(demand=0.2, variation=0.3, correlation=10.0, seed=12), 240.0)
    table = measure(run, seed=5)
    outputs = evaluate_groups(table, model, THRUSTER)
    calibration = model.pair("MVa", "MVr")
    assert calibration.whitener.noise == "kernels"
    z, weights = normalised_pair(outputs, model, 0, 1, calibration.scale)
    assert weights is not None
    batch = batch_tests(z, outputs.valid, calibration.whitener, 1e3, weights)
    stream = ResidualStream(calibration.whitener, 1e3)
    held = {name: np.zeros(len(z)) for name in RESIDUAL_TESTS}
    for k in range(len(z)):
        stream.push(z[k : k + 1], outputs.valid[k : k + 1], weights.piece(k, k + 1))
        for name in RESIDUAL_TESTS:
            held[name][k] = stream.ratios[name]
    assert batch.alarm_index is not None and stream.alarm is not None
    assert stream.alarm.index == batch.alarm_index
    for name in RESIDUAL_TESTS:
        assert np.allclose(held[name], batch.ratios[name], atol=1e-9), name


def test_the_parameter_filter_learns_a_constant_bias_of_known_covariance() -> None:
    rng = np.random.default_rng(3)
    covariance = np.diag([4.0, 1.0, 0.25])
    regressors = rng.standard_normal((4000, 3)) * 0.3 + np.array([1.0, 0.5, -0.2])
    spread = []
    for _ in range(40):
        bias = rng.multivariate_normal(np.zeros(3), covariance)
        values = regressors @ bias + rng.standard_normal(4000)
        innovations = parameter_filter(values, regressors, covariance_root(covariance))[0]
        spread.append(np.mean(innovations[2000:] ** 2))
    # The bias alone would add h·V·hᵀ ≈ 4.3 to the variance; learnt, it leaves white noise.
    assert np.mean(spread) == pytest.approx(1.0, abs=0.05)



def _joined(pieces: list[tuple[int, NoiseWeights | None]]) -> NoiseWeights:
    """The weights of consecutive pushes as one record (zeros where a push had none)."""
    known = next(w for _, w in pieces if w is not None)
    width = 0 if known.covariance is None else len(known.covariance)
    whole = []
    for count, weights in pieces:
        if weights is None:
            zero = np.zeros(count)
            weights = NoiseWeights(zero, zero, zero, zero, known.smoother,
                                   np.zeros((count, width)), known.covariance)
        whole.append(weights)
    gradients = [w.gradient for w in whole]
    return NoiseWeights(
        *(np.concatenate([getattr(w, name) for w in whole])
          for name in ("normaliser", "smooth", "cross", "derivative")),
        known.smoother,
        None if any(g is None for g in gradients) else np.concatenate(gradients),
        known.covariance,
    )


def test_the_monitor_gives_the_batch_numbers_of_its_frames_for_every_pair(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Every pair — blocks of 8 to 16 samples against frames of 10 — sees in the monitor
    the numbers the batch tests give on the residuals and weights of its frames."""
    from dpfdi.detect.settings import DetectionSettings
    from dpfdi.supervisor.monitor import FRAME, Monitor

    model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    run = simulate(StationKeeping(demand=0.2, variation=0.3, correlation=10.0, seed=12), 120.0)
    table = measure(run, seed=5)
    monitor = Monitor(model, THRUSTER, DetectionSettings())
    assert {s.whitener.block for s in monitor.pairs.values()} - {FRAME}
    pushed: dict[int, list[tuple[np.ndarray, np.ndarray, NoiseWeights | None]]] = {}
    original = ResidualStream.push

    def record(self: ResidualStream, values: np.ndarray, valid: np.ndarray,
               weights: NoiseWeights | None = None) -> object:
        pushed.setdefault(id(self), []).append((np.array(values), np.array(valid), weights))
        return original(self, values, valid, weights)

    monkeypatch.setattr(ResidualStream, "push", record)
    held: dict[tuple[int, int], list[tuple[int, dict[str, float]]]] = {k: [] for k in monitor.pairs}
    columns = list(table.columns[1:])
    for time, row in zip(table["time"], table[columns].to_numpy(), strict=True):
        monitor.push(float(time), dict(zip(columns, row, strict=True)))
        for key, stream in monitor.pairs.items():
            held[key].append((stream.index, dict(stream.ratios)))
    tests = len(monitor.pairs) * len(RESIDUAL_TESTS) + len(monitor.devices)
    run_length = DetectionSettings().test_run_length(tests, model.sample_rate)
    for key, stream in monitor.pairs.items():
        frames = pushed[id(stream)]
        z = np.concatenate([values for values, _, _ in frames])
        valid = np.concatenate([ok for _, ok, _ in frames])
        weights = _joined([(len(values), w) for values, _, w in frames])
        batch = batch_tests(z, valid, stream.whitener, run_length, weights)
        for index, ratios in held[key]:
            for name in RESIDUAL_TESTS:
                if index:
                    assert ratios[name] == pytest.approx(batch.ratios[name][index - 1], abs=1e-9)


def test_a_block_step_filters_as_numpy_solves_and_a_singular_system_raises() -> None:
    from dpfdi.detect.last_block import filter_step

    rng = np.random.default_rng(5)
    matrix = rng.normal(size=(8, 8))
    matrix = matrix @ matrix.T + np.eye(8)
    known, h = rng.normal(size=8), rng.normal(size=8)
    innovation, after, learnt = filter_step(0.7, h, matrix, known)
    solved = np.linalg.solve(matrix, np.column_stack([known, h]))
    expected = (0.7 - h @ solved[:, 0]) / np.sqrt(1.0 + h @ solved[:, 1])
    assert innovation == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(after, matrix + np.outer(h, h), rtol=1e-15)
    np.testing.assert_allclose(learnt, known + 0.7 * h, rtol=1e-15)
    with pytest.raises(np.linalg.LinAlgError):
        filter_step(0.7, np.ones(3), np.zeros((3, 3)), np.zeros(3))
