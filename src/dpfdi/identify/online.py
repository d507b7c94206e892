"""On-line identification of a system's model from consecutive table chunks.

The equations are those of :func:`~dpfdi.identify.identify` (8)–(10), on the
primary instruments and on their twins; :class:`~dpfdi.identify.recursive.RecursiveLeastSquares`
learns them frame by frame.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError, InputDataError
from dpfdi.identify.fit import _blocks, _equations, _first_group_of_each_function
from dpfdi.identify.model import IdentifiedModel
from dpfdi.identify.recursive import RecursiveLeastSquares
from dpfdi.redundancy.system import System
from dpfdi.state import pack, unpack

if TYPE_CHECKING:
    import pandas as pd

FloatArray = NDArray[np.float64]

__all__ = ["OnlineIdentifier"]


class OnlineIdentifier:
    """Keep a system's model identified on line from consecutive table chunks.

    Each chunk (the system's columns, sample-aligned, continuing the last) gives
    equations learnt in frames of ``frame`` seconds; a chunk's last samples wait for
    the next, so every sample gives its equations once whatever the chunking, and
    equations whose filter window reaches a missing (NaN) input are skipped.
    With ``means`` each frame gives the *mean* of its equations instead (one per
    pair of functions and set, over the samples both sets have; none if fewer than
    half), and the estimator learns the equation error from the sets' mean residual:
    frames long against an unmeasured disturbance's periods average it out of the
    equations, and what is left of it is counted in the covariance (docs/equations.md,
    "Tracking under an unmeasured load").
    ``options`` go to the :attr:`estimator`, which also freezes and unfreezes.

    >>> from dpfdi.identify import identify
    >>> from dpfdi.plant import StationKeeping, StepTest, simulate
    >>> from dpfdi.configuration import THRUSTER
    >>> from dpfdi.sensors import measure
    >>> model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    >>> online = OnlineIdentifier(THRUSTER, model)
    >>> online.update(measure(simulate(StationKeeping(), 120.0), seed=2))
    >>> online.estimator.rows, round(online.time, 1)
    (1170, 118.0)
    """

    def __init__(
        self, system: System, model: IdentifiedModel, *, frame: float = 1.0,
        means: bool = False, **options: Any,
    ) -> None:
        if model.parameter_names != system.parameter_names:
            raise ConfigError(f"the model does not belong to the system {system.name!r}")
        self.frame_samples = int(round(frame * model.sample_rate))
        if self.frame_samples < 1:
            raise ConfigError(f"frame must be at least one sample, got {frame} s")
        self.system, self.model = system, model
        self._groups = _first_group_of_each_function(system)
        if len(self._groups) < 2:
            raise ConfigError("on-line identification needs at least two model functions")
        twins = [system.twin_group(g) for g in self._groups]
        self._twins = [t for t in twins if t is not None] if None not in twins else []
        devices = {d for g in [*self._groups, *self._twins] for d in g.devices}
        self._columns = ["time", *sorted(devices)]
        self._smoother = model.smoother
        self.means = bool(means)
        correlation_time = self._correlation_time()
        if self.means:  # one equation per frame: its mean's variance, independent frames
            variance = model.residual_variance / (2.0 if self._twins else 1.0)
            self.estimator = RecursiveLeastSquares(
                model.theta, model.covariance, common_error=True, correlation_time=1.0,
                noise_variance=variance * min(correlation_time / self.frame_samples, 1.0),
                **options,
            )
        else:
            self.estimator = RecursiveLeastSquares.from_model(
                model, twins=bool(self._twins), correlation_time=correlation_time, **options
            )
        #: The samples kept for the next chunk, by column (arrays: no table per chunk).
        self._tail: dict[str, FloatArray] = {column: np.zeros(0) for column in self._columns}
        self._time = math.nan

    @property
    def time(self) -> float:
        """Time of the last sample whose equations were processed (NaN before the first)."""
        return self._time

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns a chunk must have: ``time`` and the instruments used."""
        return tuple(self._columns)

    def as_model(self) -> IdentifiedModel:
        """The initial model with the current parameters and covariance."""
        return self.estimator.as_model(self.model)

    def update(
        self, chunk: pd.DataFrame | Mapping[str, Any], source: str = "<chunk>"
    ) -> None:
        """Learn from the next chunk of samples (a table, or its columns by name)."""
        missing = [c for c in self._columns if c not in chunk]
        if missing:
            raise InputDataError(source, f"missing columns {', '.join(missing)}")
        buffer = {c: np.concatenate([self._tail[c], np.asarray(chunk[c], dtype=float)])
                  for c in self._columns}
        margin = self._smoother.margin
        size = len(buffer["time"])
        used = (size - 2 * margin) // self.frame_samples * self.frame_samples
        if used < 1:
            self._tail = buffer
            return
        window = {c: values[: used + 2 * margin] for c, values in buffer.items()}
        blocks, count = len(self._groups) - 1, len(self.system.parameter_names)
        sets = []
        evaluated = _blocks(window, self.system, self._groups + self._twins, self._smoother)
        first = len(self._groups)
        for part in [evaluated[:first], evaluated[first:]] if self._twins else [evaluated]:
            x, y = _equations(part)
            sets.append((x.reshape(blocks, used, count), y.reshape(blocks, used)))
        for start in range(0, used, self.frame_samples):
            rows = slice(start, start + self.frame_samples)
            if self.means:
                equations = _frame_means([part[:, rows] for pair in sets for part in pair])
            else:
                equations = [
                    part[:, rows].reshape(-1, *part.shape[2:]) for pair in sets for part in pair
                ]
            self.estimator.update(*equations, series=blocks)
        self._time = float(window["time"][margin + used - 1])
        self._tail = {c: values[used:] for c, values in buffer.items()}

    def get_state(self) -> dict[str, Any]:
        """The estimator's memory and the samples kept for the next chunk (packed: a row
        per column), JSON-ready."""
        tail = pack(np.array([self._tail[c] for c in self._columns], dtype=float))
        time = None if math.isnan(self._time) else self._time
        return {"estimator": self.estimator.get_state(), "tail": tail, "time": time}

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state` (a tail saved as lists by column is read too)."""
        self.estimator.set_state(state["estimator"])
        saved = state["tail"]
        if "float64" in saved:
            rows = unpack(saved)
            self._tail = {c: rows[k].copy() for k, c in enumerate(self._columns)}
        else:
            self._tail = {
                c: np.array([math.nan if v is None else v for v in saved[c]], dtype=float)
                for c in self._columns
            }
        self._time = math.nan if state["time"] is None else float(state["time"])

    def _correlation_time(self) -> float:
        """The longest calibrated correlation time of the compared pairs (else ``1/sum(g²)``)."""
        first = self._groups[0].name
        pairs = {
            key for g in self._groups[1:] for key in (f"{first}|{g.name}", f"{g.name}|{first}")
        }
        times = [c.correlation_time for key, c in self.model.calibration.items() if key in pairs]
        return max([1.0, *times] if times else [1.0 / self._smoother.smoothing_gain])


def _frame_means(parts: list[FloatArray]) -> list[FloatArray]:
    """Each set's equations of one frame (``X`` as series × rows × parameters, ``y`` as
    series × rows, alternating) → their means over the rows every set has finite, one
    row per series; NaN where fewer than half the rows are."""
    series, rows = np.shape(parts[1])
    finite = np.ones((series, rows), dtype=bool)
    for part in parts:
        finite &= np.isfinite(part).all(axis=2) if part.ndim == 3 else np.isfinite(part)
    count = finite.sum(axis=1)
    enough = count >= rows / 2.0
    means = []
    for part in parts:
        mask = finite[:, :, None] if part.ndim == 3 else finite
        total = np.where(mask, part, 0.0).sum(axis=1)
        scale = np.where(enough, 1.0 / np.maximum(count, 1), np.nan)
        means.append(total * (scale[:, None] if part.ndim == 3 else scale))
    return means
