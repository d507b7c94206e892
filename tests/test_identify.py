"""Identification recovers the simulator's parameters within their covariance intervals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom

from dpfdi.configuration import THRUSTER
from dpfdi.errors import ModelFileError
from dpfdi.identify import GaussianSmoother, IdentifiedModel, fit_least_squares, identify
from dpfdi.plant import Response, ThrusterParameters
from dpfdi.sensors import measure


def true_parameters(p: ThrusterParameters) -> np.ndarray:
    rho_d5 = p.water_density * p.diameter**5
    return np.array(
        [
            p.armature_resistance,
            4 * math.pi**2 * p.shaft_inertia,
            4 * math.pi**2 * p.friction,
            2 * math.pi * p.kq0_ahead * rho_d5,
            2 * math.pi * p.kq0_astern * rho_d5,
        ]
    )


SEEDS = range(11, 19)


def test_true_parameters_lie_in_their_95_percent_intervals_across_seeds(
    step_run: Response,
) -> None:
    truth = true_parameters(step_run.parameters)
    inside = 0
    total = 0
    for seed in SEEDS:
        model = identify(measure(step_run, seed=seed), THRUSTER)
        low, high = model.interval(0.95)
        inside += int(np.sum((low <= truth) & (truth <= high)))
        total += truth.size
        # No parameter may be far outside: 99.9 % intervals always hold.
        wide_low, wide_high = model.interval(0.999)
        assert np.all((wide_low <= truth) & (truth <= wide_high)), seed
    # With honest 95 % intervals, fewer than this many misses has probability > 0.999.
    allowed_misses = int(binom.ppf(0.999, total, 0.05))
    assert total - inside <= allowed_misses, f"{total - inside} of {total} intervals missed"


def test_plain_least_squares_on_noisy_regressors_is_biased_but_ours_is_not(
    step_run: Response,
) -> None:
    table = measure(step_run, seed=3)
    smoother = GaussianSmoother()
    from dpfdi.redundancy.functions import active_terms, reactive_regressors

    power, copper = active_terms(table["ia"], table["va"], smoother)
    x = np.column_stack([copper, reactive_regressors(table["n"].to_numpy(), smoother)])
    inside = slice(smoother.margin, -smoother.margin)
    plain = fit_least_squares(x[inside], power[inside])
    truth = true_parameters(step_run.parameters)
    model = identify(table, THRUSTER)
    assert abs(model.theta[1] - truth[1]) < abs(plain.theta[1] - truth[1])


def test_model_round_trips_through_json(model: IdentifiedModel, tmp_path: Path) -> None:
    path = tmp_path / "model.json"
    model.save(path)
    again = IdentifiedModel.load(path)
    assert np.array_equal(again.theta, model.theta)
    assert np.array_equal(again.covariance, model.covariance)
    assert again.noise == model.noise
    assert again.calibration == model.calibration


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "invalid JSON"),
        ("{not json", "invalid JSON at line 1"),
        ('{"format": "other"}', "not a dpfdi model file"),
        ('{"format": "dpfdi-model/1"}', "missing field"),
        ("[1, 2]", "not a dpfdi model file"),
    ],
)
def test_unreadable_model_files_are_refused_with_the_file_name(
    tmp_path: Path, content: str, message: str
) -> None:
    path = tmp_path / "model.json"
    path.write_text(content)
    with pytest.raises(ModelFileError, match=message) as error:
        IdentifiedModel.load(path)
    assert str(path) in str(error.value)


def test_a_truncated_model_file_names_the_missing_field(
    model: IdentifiedModel, tmp_path: Path
) -> None:
    data = model.to_dict()
    del data["noise"]
    path = tmp_path / "model.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="'noise'"):
        IdentifiedModel.load(path)


def test_missing_model_file(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="cannot read"):
        IdentifiedModel.load(tmp_path / "absent.json")


def test_noise_levels_are_estimated_from_the_twins(model: IdentifiedModel) -> None:
    assert model.noise["ia"] == pytest.approx(10.0, rel=0.1)
    assert model.noise["va"] == pytest.approx(2.5, rel=0.1)
    assert model.noise["n"] == pytest.approx(0.005, rel=0.1)


def test_gaussian_derivative_is_exact_on_polynomials_and_robust_to_noise() -> None:
    s = GaussianSmoother(width=0.3, sample_rate=10.0)
    t = np.arange(0.0, 20.0, 0.1)
    core = slice(s.margin, -s.margin)
    assert np.allclose(s.derivative(3 * t**2)[core], 6 * t[core], atol=1e-6)
    noise = np.random.default_rng(0).standard_normal(200_000) * 0.01
    raw = np.std(np.diff(noise) / 0.1)
    assert np.std(s.derivative(noise)) < raw / 5
