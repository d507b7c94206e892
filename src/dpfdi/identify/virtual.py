"""Virtual sensors: each physical variable estimated from the others, for validated signals.

When every instrument of a variable has failed, the DP controller still needs a
value. A virtual sensor estimates it from the other variables by least squares
on fault-free data, with features ``1, x, x·|x|`` of each other variable and
the products of pairs — enough for the DC machine (``n = (V_a - R_a·I_a)/K``) and
the steady propeller load (``I_a ∝ n·|n|``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

__all__ = ["VirtualSensor", "fit_virtual_sensors"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class VirtualSensor:
    """``variable ≈ features(inputs) @ coefficients``, with the fit's residual spread."""

    variable: str
    inputs: tuple[str, ...]
    coefficients: tuple[float, ...]
    residual_std: float

    def estimate(self, values: Mapping[str, float]) -> float:
        """The estimate from the other variables' values (NaN when one is missing).

        >>> v = VirtualSensor("y", ("x",), (1.0, 2.0, 0.0), 0.1)
        >>> v.estimate({"x": 3.0})
        7.0
        """
        row = _features(np.array([[values.get(name, np.nan) for name in self.inputs]]))
        return float((row @ np.asarray(self.coefficients))[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return {
            "inputs": list(self.inputs),
            "coefficients": list(self.coefficients),
            "residual_std": self.residual_std,
        }

    @classmethod
    def from_dict(cls, variable: str, data: Mapping[str, Any]) -> VirtualSensor:
        """Inverse of :meth:`to_dict`."""
        return cls(
            variable,
            tuple(str(x) for x in data["inputs"]),
            tuple(float(x) for x in data["coefficients"]),
            float(data["residual_std"]),
        )


def _features(columns: FloatArray) -> FloatArray:
    parts = [np.ones((len(columns), 1)), columns, columns * np.abs(columns)]
    pairs = [columns[:, [a]] * columns[:, [b]] for a, b in combinations(range(columns.shape[1]), 2)]
    return np.hstack(parts + pairs)


def fit_virtual_sensors(
    table: pd.DataFrame, variables: Mapping[str, tuple[str, ...]]
) -> dict[str, VirtualSensor]:
    """One virtual sensor per variable, from the mean of the other variables' instruments."""
    means = {
        name: table[list(sensors)].to_numpy(float).mean(axis=1)
        for name, sensors in variables.items()
        if all(s in table.columns for s in sensors)
    }
    sensors: dict[str, VirtualSensor] = {}
    for name, target in means.items():
        inputs = tuple(other for other in means if other != name)
        if not inputs:
            continue
        design = _features(np.column_stack([means[other] for other in inputs]))
        coefficients, *_ = np.linalg.lstsq(design, target, rcond=None)
        residual = target - design @ coefficients
        sensors[name] = VirtualSensor(
            name, inputs, tuple(float(c) for c in coefficients), float(np.std(residual))
        )
    return sensors
