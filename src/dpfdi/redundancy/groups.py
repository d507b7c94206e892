"""Evaluate every group's model function on a recording."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import NoiseWeights
from dpfdi.filters import GaussianSmoother
from dpfdi.redundancy.fitted import FittedModel
from dpfdi.redundancy.system import System

if TYPE_CHECKING:
    import pandas as pd


__all__ = ["GroupOutputs", "evaluate_groups", "group_inputs"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class GroupOutputs:
    """Each group's model-function value and its predicted noise variance over time.

    ``values`` and ``variances`` have shape (groups, samples); ``gradients``
    (groups, samples, parameters) holds each value's derivative with respect to
    the full parameter vector, for propagating its covariance; ``valid`` marks the
    samples away from the record's ends, where the filters are fully supported.
    ``shared_variances`` holds, for pairs of groups that read a common instrument,
    the predicted variance of their difference — the shared noise cancels in it,
    so it is not the sum of the two groups' variances. ``sensitivities`` holds each
    group's linearised response to each instrument's noise, by device (``device²``
    for a second-order term; None for a function that cannot give it).
    """

    names: tuple[str, ...]
    time: FloatArray
    values: FloatArray
    variances: FloatArray
    gradients: FloatArray
    valid: NDArray[np.bool_]
    shared_variances: dict[tuple[int, int], FloatArray] = field(default_factory=dict)
    sensitivities: tuple[dict[str, tuple[FloatArray, FloatArray]] | None, ...] = ()
    #: Each group's sums of its sensitivities over its sources, ``(Σa², Σa·b, Σb²)``, when
    #: its function gave them (None otherwise).
    noise_sums: tuple[tuple[FloatArray, FloatArray, FloatArray] | None, ...] = ()

    def noise_weights(
        self, first: int, second: int, normaliser: FloatArray, smoother: GaussianSmoother,
        covariance: FloatArray | None = None,
    ) -> NoiseWeights | None:
        """The noise of ``normaliser·(MV_first - MV_second)``, from both groups'
        sensitivities (an instrument they share cancels), or None when a function
        cannot give them; with the parameters' ``covariance``, also the residual's
        gradient with respect to them."""
        if len(self.sensitivities) <= max(first, second):
            return None
        one, other = self.sensitivities[first], self.sensitivities[second]
        if one is None or other is None:
            return None
        sums = self.noise_sums
        if len(sums) > max(first, second) and sums[first] is not None and (
                sums[second] is not None and not one.keys() & other.keys()):
            # No source in common: the pair's sums are the groups' own.
            (a1, c1, d1), (a2, c2, d2) = sums[first], sums[second]  # type: ignore[misc]
            smooth, cross, derivative = a1 + a2, c1 + c2, d1 + d2
        else:
            smooth, cross, derivative = _pair_sums(one, other, self.time.shape)
        gradient = None
        if covariance is not None:
            gradient = self.gradients[first] - self.gradients[second]
        return NoiseWeights(np.asarray(normaliser, dtype=float), smooth, cross, derivative,
                            smoother, gradient, covariance)


def _pair_sums(
    one: Mapping[str, tuple[FloatArray, FloatArray]],
    other: Mapping[str, tuple[FloatArray, FloatArray]], shape: tuple[int, ...],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``Σa²``, ``Σa·b`` and ``Σb²`` of the difference of two groups over their noise
    sources (a source they share enters once, as the difference of its sensitivities;
    zeros without any source)."""
    smooth = cross = derivative = None
    for source in set(one) | set(other):
        if source not in other:
            a, b = one[source]
        elif source not in one:
            a, b = other[source]  # its sign does not change the noise
        else:
            a = one[source][0] - other[source][0]
            b = one[source][1] - other[source][1]
        smooth = a * a if smooth is None else smooth + a * a
        cross = a * b if cross is None else cross + a * b
        derivative = b * b if derivative is None else derivative + b * b
    if smooth is None or cross is None or derivative is None:
        return np.zeros(shape), np.zeros(shape), np.zeros(shape)
    return smooth, cross, derivative


def group_inputs(
    table: pd.DataFrame | Mapping[str, Any], sensors: dict[str, str]
) -> dict[str, FloatArray]:
    """The group's inputs by role, read from the recording's columns."""
    return {role: np.asarray(table[column], dtype=float) for role, column in sensors.items()}


def evaluate_groups(
    table: pd.DataFrame | Mapping[str, Any], model: FittedModel, system: System
) -> GroupOutputs:
    """Evaluate every group's function on a recording (a table, or its columns by name).

    The columns may also hold a batch of windows (windows × samples, time along the last
    axis): each window is then evaluated as it is alone, its ends padded by the filters.

    >>> from dpfdi.plant import StepTest, simulate
    >>> from dpfdi.sensors import measure
    >>> from dpfdi.configuration import THRUSTER
    >>> from dpfdi.identify import identify
    >>> table = measure(simulate(StepTest(), 300.0), seed=1)
    >>> out = evaluate_groups(table, identify(table, THRUSTER), THRUSTER)
    >>> out.values.shape
    (4, 3000)
    """
    smoother = model.smoother
    time = np.asarray(table["time"], dtype=float)
    shape = time.shape
    count = len(system.groups)
    values = np.empty((count, *shape))
    variances = np.empty((count, *shape))
    sensitivities: list[dict[str, tuple[FloatArray, FloatArray]] | None] = [None] * count
    noise_sums: list[tuple[FloatArray, FloatArray, FloatArray] | None] = [None] * count
    gradients = np.zeros((count, *shape, len(model.theta)))
    level = (-1,) + (1,) * len(shape)  # a group's noise level against its samples
    for name, stack in system.stacks:
        members = list(stack)
        function = system.functions[name]
        where = system.parameter_slice(name)
        theta = model.theta[where]
        groups = [system.groups[k] for k in members]
        stacked = len(members) > 1
        if stacked:  # every group of the function in one call
            # np.array stacks the equal-shaped columns in one call (np.stack costs more).
            inputs = {role: np.array([table[g.sensors[role]] for g in groups], dtype=float)
                      for role in function.roles}
            noise: Mapping[str, Any] = {
                role: np.array([model.noise[g.sensors[role]] for g in groups]).reshape(level)
                for role in function.roles}
        else:
            inputs = group_inputs(table, dict(groups[0].sensors))
            noise = {role: model.noise[device] for role, device in groups[0].sensors.items()}
        constant, regressors, variance, response, sums = function.terms_and_noise(
            inputs, theta, noise, smoother)
        values[members] = constant + regressors @ theta if theta.size else constant
        variances[members] = variance
        for i, (k, group) in enumerate(zip(members, groups, strict=True)):
            gradients[k][..., where] = regressors[i] if stacked else regressors
            if response is not None:
                sensitivities[k] = {
                    _device_source(group.sensors, source): (a[i], b[i]) if stacked else (a, b)
                    for source, (a, b) in response.items()}
            if sums is not None:
                noise_sums[k] = (sums[0][i], sums[1][i], sums[2][i]) if stacked else sums
    valid = _supported(shape, smoother.margin)
    shared = {(i, j): _joint_variance(table, model, system, i, j)
              for i, j in system.sharing_pairs}
    return GroupOutputs(
        names=tuple(g.name for g in system.groups), time=time,
        values=values, variances=variances,
        gradients=gradients, valid=valid, shared_variances=shared,
        sensitivities=tuple(sensitivities), noise_sums=tuple(noise_sums),
    )


@lru_cache(maxsize=32)
def _supported(shape: tuple[int, ...], margin: int) -> NDArray[np.bool_]:
    """The samples away from the ends by more than ``margin`` (time along the last axis;
    read-only: every evaluation of that shape shares it)."""
    valid = np.ones(shape, dtype=bool)
    valid[..., :margin] = False
    valid[..., shape[-1] - margin :] = False
    valid.setflags(write=False)
    return valid


def _device_source(sensors: Mapping[str, str], source: str) -> str:
    """A function's noise source by device: ``current`` → ``ia``, ``speed²`` → ``n²``."""
    role = source.removesuffix("²")
    return sensors[role] + source[len(role):]


#: Noise realisations of the joint propagation.
_REALISATIONS = 4


def _joint_variance(
    table: pd.DataFrame | Mapping[str, Any], model: FittedModel, system: System,
    first: int, second: int,
) -> FloatArray:
    """Variance of ``MV_first - MV_second`` from the noise of every instrument they read,
    the same realisation entering both where they share one (numerical propagation)."""
    smoother = model.smoother
    groups = (system.groups[first], system.groups[second])
    devices = sorted(set(groups[0].devices) | set(groups[1].devices))

    def difference(data: pd.DataFrame | Mapping[str, Any]) -> FloatArray:
        out = []
        for group in groups:
            function = system.functions[group.function]
            theta = model.theta[system.parameter_slice(group.function)]
            out.append(function.evaluate(group_inputs(data, dict(group.sensors)), theta, smoother))
        return np.asarray(out[0] - out[1], dtype=float)

    base = difference(table)
    rng = np.random.default_rng(7)
    total = np.zeros_like(base)
    for _ in range(_REALISATIONS):
        noisy = dict(table.items()) if isinstance(table, Mapping) else table.copy()
        for device in devices:
            values = np.asarray(noisy[device], dtype=float)
            # One realisation along time, as for windows evaluated alone.
            noisy[device] = values + model.noise[device] * rng.standard_normal(values.shape[-1])
        total += (difference(noisy) - base) ** 2 / _REALISATIONS
    return smoother.average(total)
