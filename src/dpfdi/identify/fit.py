"""Identification, eqs. (8)–(10): an :class:`IdentifiedModel` from fault-free data.

:func:`identify` fits every model function at once by least squares on
fault-free data such as a step test, takes each instrument's noise as declared or
else estimates it from the difference with its twin, and calibrates each pair of
groups' residual spread.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from dpfdi.detect.decorrelate import Whitener
from dpfdi.detect.freeze import repeat_probability
from dpfdi.errors import InputDataError
from dpfdi.filters import GaussianSmoother
from dpfdi.identify.equations import (
    fit_with_priors,
    instrument_noise,
    integrated_correlation_time,
    twin_noise,
)
from dpfdi.identify.model import IdentifiedModel, PairCalibration
from dpfdi.identify.virtual import fit_virtual_sensors
from dpfdi.redundancy.residuals import twin_spread
from dpfdi.redundancy.system import Group, System

__all__ = ["identify"]

FloatArray = NDArray[np.float64]


def identify(
    table: pd.DataFrame,
    system: System,
    *,
    smoother_width: float = 0.3,
    source: str = "<data>",
) -> IdentifiedModel:
    """Identify every model function of ``system`` at once from fault-free data.

    Each function's first group is equated with the first function's:
    ``f_ref(x_ref; theta_ref) = f_k(x_k; theta_k)`` — for the thruster the power
    balance ``g*(V_a·I_a) - R_a·g*(I_a²) = MVr(n)`` — and the stacked equations are
    solved by least squares. Where each group has a twin group, the same
    regressors built from the twins serve as instrumental variables (noise in a
    regressor biases plain least squares; the twins' noise is independent of it).
    The residual of filtered data is correlated in time and its spread depends on
    the operating point, so the covariance (10) is computed in its Newey–West form.

    >>> from dpfdi.configuration import THRUSTER
    >>> from dpfdi.plant import StepTest, simulate
    >>> from dpfdi.sensors import measure
    >>> model = identify(measure(simulate(StepTest(), 600.0), seed=3), THRUSTER)
    >>> shaft_inertia = model.parameters["reactive.inertia_term"] / (4 * np.pi**2)
    >>> bool(abs(shaft_inertia - 25_000.0) < 500.0)
    True
    """
    time = table["time"].to_numpy(float)
    if len(time) < 100:
        raise InputDataError(source, f"identification needs at least 100 samples, got {len(time)}")
    sample_rate = float(1.0 / np.median(np.diff(time)))
    smoother = GaussianSmoother(width=smoother_width, sample_rate=sample_rate)
    first_groups = _first_group_of_each_function(system)
    if len(first_groups) < 2:
        raise InputDataError(source, "identification needs at least two different model functions")
    regressors, target, instruments = _stacked_equations(table, system, first_groups, smoother)
    fit = fit_with_priors(regressors, target, instruments, system, 4 * smoother.margin, source)
    estimates = twin_noise(table, system)
    model = IdentifiedModel(
        parameter_names=system.parameter_names,
        theta=fit.theta,
        covariance=fit.covariance,
        residual_variance=fit.residual_variance,
        samples=fit.samples,
        sample_rate=sample_rate,
        smoother_width=smoother_width,
        noise=instrument_noise(table, system, source, estimates),
        system=system.name,
        twin_noise=estimates,
    )
    return _calibrated(model, table, system, source)


def _first_group_of_each_function(system: System) -> list[Group]:
    seen: dict[str, Group] = {}
    for group in system.groups:
        seen.setdefault(group.function, group)
    return list(seen.values())


def _stacked_equations(
    table: pd.DataFrame | Mapping[str, Any], system: System, groups: list[Group],
    smoother: GaussianSmoother,
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """``X·theta = y`` with one block of rows per function compared with the first, and
    the same rows from the twin groups as instruments (None unless every group has a
    twin)."""
    twins = [t for t in (system.twin_group(g) for g in groups) if t is not None]
    use_twins = len(twins) == len(groups)
    blocks = _blocks(table, system, groups + twins if use_twins else groups, smoother)
    regressors, target = _equations(blocks[: len(groups)])
    return regressors, target, _equations(blocks[len(groups) :])[0] if use_twins else None


def _equations(blocks: list[tuple[FloatArray, FloatArray]]) -> tuple[FloatArray, FloatArray]:
    """The rows and targets of each group's function equated with the first group's."""
    reference_constant, reference = blocks[0]
    return (np.vstack([reference - regressors for _, regressors in blocks[1:]]),
            np.concatenate([constant - reference_constant for constant, _ in blocks[1:]]))


def _blocks(
    table: pd.DataFrame | Mapping[str, Any], system: System, groups: list[Group],
    smoother: GaussianSmoother,
) -> list[tuple[FloatArray, FloatArray]]:
    """Each group's constant and regressors (a column per parameter of the system) at the
    centres a margin from the ends; a function that stacks takes its groups in one call."""
    from dpfdi.redundancy.groups import group_inputs

    samples = len(table["time"])  # a table, or its columns by name
    inside = slice(smoother.margin, samples - smoother.margin)
    count = len(system.parameter_names)
    members: dict[str, list[int]] = {}
    for k, group in enumerate(groups):
        members.setdefault(group.function, []).append(k)
    out: list[tuple[FloatArray, FloatArray]] = [(np.zeros(0), np.zeros(0))] * len(groups)
    for name, ks in members.items():
        function = system.functions[name]
        if function.stacks and len(ks) > 1:
            sensors = [dict(groups[k].sensors) for k in ks]
            constant, regressors = function.terms(
                {role: np.stack([np.asarray(table[s[role]], dtype=float) for s in sensors])
                 for role in function.roles}, smoother)
            parts = list(zip(constant, regressors, strict=True))
        else:
            parts = [function.terms(group_inputs(table, dict(groups[k].sensors)), smoother)
                     for k in ks]
        for k, (constant, regressors) in zip(ks, parts, strict=True):
            full = np.zeros((samples, count))
            full[:, system.parameter_slice(name)] = regressors
            out[k] = (constant[inside], full[inside])
    return out


def _calibrated(
    model: IdentifiedModel, table: pd.DataFrame, system: System, source: str = "<table>"
) -> IdentifiedModel:
    from dpfdi.redundancy.groups import evaluate_groups
    from dpfdi.redundancy.residuals import normalised_pair

    outputs = evaluate_groups(table, model, system)
    calibration: dict[str, PairCalibration] = {}
    # The noise levels come from the twins' differences over the whole record.
    noise_error = 1.0 / np.sqrt(2.0 * len(table))
    for i, j in combinations(range(len(system.groups)), 2):
        normalised, weights = normalised_pair(outputs, model, i, j, 1.0)
        # With the functions' sensitivities the spread is predicted whole (the noise and
        # the parameters' covariance); otherwise a scale absorbs what the noise misses.
        scale = 1.0 if weights is not None else max(
            float(np.sqrt(np.mean(normalised[outputs.valid] ** 2))), 1.0
        )
        tau = integrated_correlation_time(normalised[outputs.valid] / scale)
        key = f"{outputs.names[i]}|{outputs.names[j]}"
        try:
            whitener = Whitener.fit(
                normalised / scale, tau, outputs.valid, weights=weights,
                exact=weights is not None, noise=None if weights is None else "kernels",
                noise_error=noise_error,
            )
        except ValueError as error:  # too few blocks of the residual to learn its whitening
            seconds = len(table) / model.sample_rate
            raise InputDataError(source, f"cannot calibrate the tests of {key} on {seconds:g} s "
                                 f"({error}; its residual stays correlated over {tau:.0f} "
                                 "samples): identify on a longer, fault-free step test"
                                 ) from None
        calibration[key] = PairCalibration(scale, tau, whitener)
    for device in system.instruments:
        twin = system.twins.get(device)
        if twin is None or f"{twin}|{device}" in calibration:
            continue
        spread = twin_spread(model.noise, device, twin)
        difference = (table[device].to_numpy(float) - table[twin].to_numpy(float)) / spread
        tau = integrated_correlation_time(difference)
        whitener = Whitener.fit(difference, tau, noise="white", exact=True,
                                noise_error=noise_error)
        calibration[f"{device}|{twin}"] = PairCalibration(1.0, tau, whitener)
    repeats = {}
    for device in system.instruments:
        values = table[device].to_numpy(float)
        repeated = int(np.sum(np.diff(values) == 0.0))
        # With no repeat seen in N steps, 3/N bounds the probability at 95 % (rule of three);
        # a declared quantum repeats readings where the data had no chance to show it (a
        # slow signal at a low operating point), so its own probability is a floor.
        quantised = repeat_probability(model.noise.get(device, 0.0), system.quanta.get(device, 0.0))
        repeats[device] = max(max(repeated, 3) / max(len(values) - 1, 1), quantised)
    virtual = fit_virtual_sensors(table, system.variables)
    return replace(
        model, calibration=calibration, repeat_probability=repeats, virtual=virtual
    )
