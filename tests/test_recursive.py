"""On-line identification and process-change detection: contracts on seeded scenarios."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd
import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.diagnosis import diagnose
from dpfdi.errors import ConfigError
from dpfdi.identify import IdentifiedModel, fit_least_squares
from dpfdi.identify.fit import _first_group_of_each_function, _stacked_equations
from dpfdi.identify.online import OnlineIdentifier
from dpfdi.identify.process_change import ProcessChangeDetector, wald_statistic
from dpfdi.identify.recursive import RecursiveLeastSquares
from dpfdi.plant import Response, StationKeeping, StepTest, ThrusterParameters, simulate
from dpfdi.plant.integrate import rk4_step
from dpfdi.plant.profiles import Profile
from dpfdi.plant.propeller import propeller_loads
from dpfdi.plant.thruster import state_derivative
from dpfdi.sensors import measure, parse_fault
from dpfdi.state import unpack

RHO_D5 = ThrusterParameters().water_density * ThrusterParameters().diameter ** 5


def fouling_run(
    profile: Profile, duration: float, start: float, end: float, rise: float
) -> Response:
    """The thruster with K_Q (ahead) rising linearly by ``rise`` from ``start`` to ``end``.

    The same RK4 as :func:`dpfdi.plant.simulate`, with the parameters of each sample.
    """
    base = ThrusterParameters()
    time = np.arange(int(round(duration * 10.0))) / 10.0
    setpoint = profile.setpoint(time, base.rated_torque)
    state = (0.0, 0.0, 0.0)
    states, load = np.empty((len(time), 3)), np.empty(len(time))
    for i, t in enumerate(time):
        share = min(max((t - start) / (end - start), 0.0), 1.0)
        p = replace(base, kq0_ahead=base.kq0_ahead * (1.0 + rise * share))
        states[i], load[i] = state, propeller_loads(state[1], 0.0, p)[1]
        for _ in range(5):
            state = rk4_step(state_derivative, t, state, (float(setpoint[i]), 0.0), p, 0.02)
    torque, speed, surge = states.T
    current = torque / base.torque_per_ampere
    return Response(
        time, states={"torque": torque, "speed": speed, "surge": surge},
        inputs={"setpoint": setpoint}, parameters=base,
        outputs={"thrust": np.zeros(len(time)), "propeller_torque": load, "current": current,
                 "voltage": base.emf_per_speed * speed + base.armature_resistance * current},
    )


def true_load(time: float, start: float, end: float, rise: float) -> float:
    share = min(max((time - start) / (end - start), 0.0), 1.0)
    return 2 * math.pi * ThrusterParameters().kq0_ahead * (1.0 + rise * share) * RHO_D5


def chunks(table: pd.DataFrame, size: int) -> list[pd.DataFrame]:
    return [table.iloc[k : k + size] for k in range(0, len(table), size)]


@pytest.fixture(scope="module")
def station_table() -> pd.DataFrame:
    return measure(simulate(StationKeeping(seed=3), 300.0), seed=4)


def test_ordinary_recursion_converges_to_the_batch_least_squares_estimate() -> None:
    rng = np.random.default_rng(5)
    x = np.column_stack([np.ones(2000), rng.uniform(-1, 1, 2000), rng.uniform(0, 3, 2000)])
    y = x @ np.array([1.0, -2.0, 0.5]) + 0.3 * rng.standard_normal(2000)
    batch = fit_least_squares(x, y)
    rls = RecursiveLeastSquares(
        np.zeros(3), 1e6 * np.eye(3), noise_variance=0.09, forgetting=1.0,
        covariance_bound=None,
    )
    for start in range(0, 2000, 10):
        rls.update(x[start : start + 10], y[start : start + 10])
    assert np.all(np.abs(rls.theta - batch.theta) < 0.1 * batch.standard_errors)
    assert np.sqrt(np.diag(rls.covariance)) == pytest.approx(batch.standard_errors, rel=0.1)


def test_instrumental_recursion_converges_to_the_batch_estimate_of_the_twin_sets(
    model: IdentifiedModel,
) -> None:
    table = measure(simulate(StepTest(), 600.0), seed=7)
    vague = replace(model, covariance=1e6 * model.covariance)
    online = OnlineIdentifier(THRUSTER, vague, forgetting=1.0, covariance_bound=None)
    for chunk in chunks(table, 100):
        online.update(chunk)
    # The batch estimate on the same equations: each set the other's instruments.
    used = table.iloc[: online.estimator.rows + 2 * model.smoother.margin]
    groups = _first_group_of_each_function(THRUSTER)
    twins = [t for t in (THRUSTER.twin_group(g) for g in groups) if t is not None]
    x, y, _ = _stacked_equations(used, THRUSTER, groups, model.smoother)
    x_twin, y_twin, _ = _stacked_equations(used, THRUSTER, twins, model.smoother)
    batch = fit_least_squares(
        np.vstack([x, x_twin]), np.concatenate([y, y_twin]), np.vstack([x_twin, x]),
        correlation_lags=4 * model.smoother.margin,
    )
    theta, errors = online.estimator.theta, np.sqrt(np.diag(online.estimator.covariance))
    assert np.all(np.abs(theta - batch.theta) < 0.25 * batch.standard_errors)
    assert np.all((errors > 0.7 * batch.standard_errors) & (errors < 2.0 * batch.standard_errors))


def test_chunking_does_not_change_the_estimate(
    model: IdentifiedModel, station_table: pd.DataFrame
) -> None:
    whole, pieces = OnlineIdentifier(THRUSTER, model), OnlineIdentifier(THRUSTER, model)
    whole.update(station_table)
    for chunk in chunks(station_table, 37):
        pieces.update(chunk)
    assert pieces.estimator.rows == whole.estimator.rows == 2970
    assert pieces.time == whole.time
    np.testing.assert_allclose(pieces.estimator.theta, whole.estimator.theta, rtol=1e-12)


def test_a_restored_identifier_goes_on_as_the_one_that_never_stopped(
    model: IdentifiedModel, station_table: pd.DataFrame
) -> None:
    """Also from a checkpoint that saved the waiting samples as lists by column."""
    first, rest = station_table.iloc[:1013], station_table.iloc[1013:]
    running = OnlineIdentifier(THRUSTER, model)
    running.update(first)
    state = running.get_state()
    listed = dict(state, tail={c: [None if np.isnan(v) else v for v in values]
                               for c, values in zip(running.columns,
                                                    unpack(state["tail"]).tolist(),
                                                    strict=True)})
    resumed = [OnlineIdentifier(THRUSTER, model) for _ in range(2)]
    for identifier, saved in zip(resumed, (state, listed), strict=True):
        identifier.set_state(json.loads(json.dumps(saved)))
    for identifier in (running, *resumed):
        identifier.update(rest)
    for identifier in resumed:
        assert identifier.time == running.time
        np.testing.assert_array_equal(identifier.estimator.theta, running.estimator.theta)


def test_a_missing_reading_skips_only_the_equations_its_filters_reach(
    model: IdentifiedModel, station_table: pd.DataFrame
) -> None:
    gap = station_table.copy()
    gap.loc[1500, "n"] = np.nan
    complete, missing = OnlineIdentifier(THRUSTER, model), OnlineIdentifier(THRUSTER, model)
    complete.update(station_table)
    missing.update(gap)
    kernel = 2 * model.smoother.margin + 1
    assert missing.estimator.rows == complete.estimator.rows - kernel
    assert np.all(np.isfinite(missing.estimator.theta))


def test_tracks_propeller_fouling_and_reports_a_rise_of_the_load_term(
    model: IdentifiedModel,
) -> None:
    start, end, rise = 300.0, 600.0, 0.10
    table = measure(fouling_run(StationKeeping(seed=3), 1200.0, start, end, rise), seed=4)
    detector = ProcessChangeDetector(model, THRUSTER, persistence=60.0)
    load = THRUSTER.parameter_names.index("reactive.load_ahead")
    reports = []
    for chunk in chunks(table, 100):
        reports.append(detector.update(chunk))
        statistics = detector.statistics
        assert statistics["active"] < detector.thresholds["active"]  # R_a never moves
        estimator, now = detector.identifier.estimator, detector.identifier.time
        if now >= end + 100.0:  # the hold: the true load term inside the 99 % interval
            spread = math.sqrt(estimator.covariance[load, load])
            assert abs(estimator.theta[load] - true_load(now, start, end, rise)) < 2.58 * spread
    first = next(i for i, report in enumerate(reports) if report is not None)
    assert all(report is None for report in reports[:first])
    report = reports[first]
    assert report is not None and report.since > start
    change = detector.change
    assert change is not None and change.function == "reactive"
    assert [p.name for p in change.changed] == ["reactive.load_ahead"]
    load_change = change.changed[0]
    expected = true_load(end, start, end, rise) / model.theta[load] - 1.0
    low, high = load_change.interval
    assert low < expected < high
    assert load_change.relative_change == pytest.approx(0.10, abs=0.02)
    assert "reactive.load_ahead +" in change.describe()
    assert json.loads(json.dumps(change.to_dict()))["function"] == "reactive"


def test_freezing_at_detection_keeps_the_pre_fault_model_while_learning_would_drift(
    model: IdentifiedModel,
) -> None:
    run = simulate(StationKeeping(seed=3), 600.0)
    table = measure(run, [parse_fault("n:drift=0.0005@300")], seed=4)
    detected_at = diagnose(table, model, THRUSTER).detected_at
    assert detected_at is not None and 300.0 < detected_at < 330.0
    detector = ProcessChangeDetector(model, THRUSTER, persistence=60.0)
    unfrozen = OnlineIdentifier(THRUSTER, model, gate=None)
    gated = OnlineIdentifier(THRUSTER, model)
    pre_fault = frozen_at = None
    for chunk in chunks(table, 100):
        suspected = bool(chunk["time"].iloc[-1] >= detected_at)
        if suspected and frozen_at is None:
            frozen_at = detector.identifier.estimator.theta
        assert detector.update(chunk, sensor_fault_suspected=suspected) is None
        unfrozen.update(chunk)
        gated.update(chunk)
        if detector.identifier.time < 300.0:
            estimator = detector.identifier.estimator
            pre_fault = estimator.theta, np.sqrt(np.diag(estimator.covariance))
    assert pre_fault is not None and frozen_at is not None
    theta, spread = pre_fault
    kept = detector.identifier.estimator
    assert kept.frozen == "sensor fault suspected"
    np.testing.assert_array_equal(kept.theta, frozen_at)
    assert np.all(np.abs(kept.theta - theta) < 2.0 * spread)
    assert np.max(np.abs(unfrozen.estimator.theta - theta) / spread) > 10.0
    # Unfrozen, the gate stops learning once the twin equations disagree grossly.
    assert gated.estimator.rejected_frames > 100
    assert np.all(np.abs(gated.estimator.theta - theta) < 5.0 * spread)


def test_state_round_trips_through_json(
    model: IdentifiedModel, station_table: pd.DataFrame
) -> None:
    first, rest = station_table.iloc[:1999], station_table.iloc[1999:]
    original = ProcessChangeDetector(model, THRUSTER)
    original.update(first)
    original.identifier.estimator.freeze("test")
    resumed = ProcessChangeDetector(model, THRUSTER)
    resumed.set_state(json.loads(json.dumps(original.get_state())))
    assert resumed.identifier.estimator.frozen == "test"
    for detector in (original, resumed):
        detector.identifier.estimator.unfreeze()
        detector.update(rest)
    assert resumed.identifier.time == original.identifier.time
    np.testing.assert_array_equal(resumed.identifier.estimator.theta,
                                  original.identifier.estimator.theta)
    np.testing.assert_array_equal(resumed.identifier.estimator.covariance,
                                  original.identifier.estimator.covariance)
    with pytest.raises(ValueError, match="not a recursive least-squares state"):
        resumed.identifier.estimator.set_state({"format": "other"})


def test_as_model_copies_the_base_with_the_current_estimate(
    model: IdentifiedModel, station_table: pd.DataFrame
) -> None:
    online = OnlineIdentifier(THRUSTER, model)
    online.update(station_table)
    copy = online.as_model()
    np.testing.assert_array_equal(copy.theta, online.estimator.theta)
    assert copy.noise == model.noise and copy.calibration == model.calibration
    assert not np.array_equal(copy.theta, model.theta)


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"forgetting": 0.0}, "forgetting"),
        ({"drift": -0.1}, "drift"),
        ({"covariance_bound": 0.0}, "covariance_bound"),
        ({"gate": 0.0}, "gate"),
        ({"noise_variance": 0.0}, "noise_variance"),
        ({"correlation_time": 0.5}, "correlation_time"),
        ({"covariance": -np.eye(2)}, "positive definite"),
    ],
)
def test_a_bad_parameter_is_refused_at_construction(options: dict[str, Any], name: str) -> None:
    arguments: dict[str, Any] = {"theta": np.zeros(2), "covariance": np.eye(2)}
    arguments["noise_variance"] = 1.0
    with pytest.raises(ConfigError, match=name):
        RecursiveLeastSquares(**{**arguments, **options})


def test_detector_settings_are_checked_and_the_wald_statistic_is_chi_square(
    model: IdentifiedModel,
) -> None:
    for options in ({"false_alarm": 1.5}, {"persistence": -1.0}, {"level": 1.0}):
        with pytest.raises(ConfigError, match=next(iter(options))):
            ProcessChangeDetector(model, THRUSTER, **options)
    rng = np.random.default_rng(2)
    covariance = np.array([[2.0, 0.6], [0.6, 1.0]])
    draws = rng.multivariate_normal(np.zeros(2), covariance, 4000)
    statistics = [wald_statistic(d, covariance) for d in draws]
    assert np.mean(statistics) == pytest.approx(2.0, abs=0.15)
