"""Groups of instruments and the model function each evaluates, eq. (26).

A group reads only its own physical sensors, so a fault of one sensor disturbs
one group only. Each sensor of a group has a twin (its redundant instrument)
read by the corresponding group on the other side.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from dpfdi.redundancy.functions import (
    active_power,
    active_power_variance,
    active_terms,
    reactive_power,
    reactive_power_variance,
    reactive_regressors,
)

if TYPE_CHECKING:
    from dpfdi.identify.model import ThrusterModel

__all__ = ["DEFAULT_GROUPS", "DEFAULT_TWINS", "Group", "GroupOutputs", "evaluate_groups"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Group:
    """A model function evaluated on a set of instruments.

    Attributes
    ----------
    name : str
        Display name, e.g. ``"MVa'"``.
    function : str
        ``"active"`` (reads ``current`` and ``voltage``) or ``"reactive"`` (reads ``speed``).
    sensors : Mapping[str, str]
        Role of each input → the instrument (column) that provides it.
    """

    name: str
    function: str
    sensors: Mapping[str, str]

    @property
    def devices(self) -> tuple[str, ...]:
        """The instruments this group reads."""
        return tuple(self.sensors.values())


#: The paper's four groups, in the order of Table I/II.
DEFAULT_GROUPS: tuple[Group, ...] = (
    Group("MVa", "active", {"current": "ia", "voltage": "va"}),
    Group("MVr", "reactive", {"speed": "n"}),
    Group("MVa'", "active", {"current": "ia_r", "voltage": "va_r"}),
    Group("MVr'", "reactive", {"speed": "n_r"}),
)

#: Each instrument's redundant twin.
DEFAULT_TWINS: Mapping[str, str] = {
    "ia": "ia_r", "ia_r": "ia", "va": "va_r", "va_r": "va", "n": "n_r", "n_r": "n",
}


@dataclass(frozen=True)
class GroupOutputs:
    """Each group's model-function value and its predicted noise variance over time.

    ``values`` and ``variances`` have shape (groups, samples); ``gradients``
    (groups, samples, parameters) holds each value's derivative with respect to
    the parameters, for propagating their covariance; ``valid`` marks the samples
    away from the record's ends, where the filters are fully supported.
    """

    names: tuple[str, ...]
    time: FloatArray
    values: FloatArray
    variances: FloatArray
    gradients: FloatArray
    valid: NDArray[np.bool_]


def evaluate_groups(
    table: pd.DataFrame, model: ThrusterModel, groups: Sequence[Group] = DEFAULT_GROUPS
) -> GroupOutputs:
    """Evaluate every group's function on a recording.

    >>> from dpfdi.plant import StepTest, simulate
    >>> from dpfdi.sensors import measure
    >>> from dpfdi.identify import identify
    >>> table = measure(simulate(StepTest(), 300.0), seed=1)
    >>> out = evaluate_groups(table, identify(table))
    >>> out.values.shape
    (4, 3000)
    """
    smoother = model.smoother
    theta = model.theta
    values = []
    variances = []
    gradients = []
    for group in groups:
        s = group.sensors
        if group.function == "active":
            current = table[s["current"]].to_numpy(float)
            voltage = table[s["voltage"]].to_numpy(float)
            values.append(active_power(current, voltage, theta, smoother))
            gradient = np.zeros((len(current), len(theta)))
            gradient[:, 0] = -active_terms(current, voltage, smoother)[1]
            gradients.append(gradient)
            variances.append(
                active_power_variance(
                    current, voltage, theta,
                    model.noise[s["current"]], model.noise[s["voltage"]], smoother,
                )
            )
        elif group.function == "reactive":
            speed = table[s["speed"]].to_numpy(float)
            values.append(reactive_power(speed, theta, smoother))
            gradient = np.zeros((len(speed), len(theta)))
            gradient[:, 1:] = reactive_regressors(speed, smoother)
            gradients.append(gradient)
            noise = model.noise[s["speed"]]
            variances.append(reactive_power_variance(speed, theta, noise, smoother))
        else:
            raise ValueError(f"group {group.name!r}: unknown function {group.function!r}")
    time = table["time"].to_numpy(float)
    valid = np.ones(len(time), dtype=bool)
    valid[: smoother.margin] = False
    valid[len(time) - smoother.margin :] = False
    return GroupOutputs(
        names=tuple(g.name for g in groups), time=time,
        values=np.vstack(values), variances=np.vstack(variances),
        gradients=np.stack(gradients), valid=valid,
    )
