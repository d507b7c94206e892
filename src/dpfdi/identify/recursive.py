"""On-line identification: recursive least squares with forgetting on the stacked equations.

:class:`RecursiveLeastSquares` keeps the estimate of :func:`~dpfdi.identify.identify`
up to date from new data, frame by frame, with exponential forgetting so that a
slow change of the plant (propeller fouling raising K_Q) is tracked.
:class:`OnlineIdentifier` builds the frames from table chunks with the same
equations (8)–(10) as the batch identification: ``X·theta = y``, one block of rows
per model function compared with the first, the twins' regressors as instruments.

The estimator works in information form, ``A = sum λ^k·ZᵀX``, ``b = sum λ^k·Zᵀy``:
with instrumental variables ``ZᵀX`` is not symmetric, so the covariance-form
recursion (and its Joseph form) does not apply, while a 5×5 solve per frame in
coordinates whitened by the initial covariance is cheap and well conditioned.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from dpfdi.errors import ConfigError, InputDataError
from dpfdi.identify.model import (
    IdentifiedModel,
    _first_group_of_each_function,
    _stacked_equations,
)
from dpfdi.redundancy.system import System

__all__ = [
    "DEFAULT_COVARIANCE_BOUND",
    "DEFAULT_FORGETTING",
    "OnlineIdentifier",
    "RecursiveLeastSquares",
    "forgetting_for_memory",
]

FloatArray = NDArray[np.float64]

#: Identifier and version of :meth:`RecursiveLeastSquares.state`.
STATE_FORMAT = "dpfdi-rls/1"


def forgetting_for_memory(memory: float, frame: float = 1.0) -> float:
    """Forgetting factor ``λ = 1 - frame/memory`` for a memory of ``memory`` seconds.

    Data ``k`` frames old weigh ``λ^k``; the weights sum to ``memory/frame`` frames.

    >>> round(forgetting_for_memory(1800.0), 6)
    0.999444
    """
    if not 0.0 < frame <= memory:
        raise ConfigError(f"memory ({memory} s) must be at least one frame ({frame} s)")
    return 1.0 - frame / memory


#: One frame per second, a memory of 30 min: K_Q fouling over an hour is followed with a lag
#: of about 30 min, while the random error of a station-keeping estimate stays a few per cent.
DEFAULT_FORGETTING = forgetting_for_memory(1800.0)

#: How many equations the identified residual variance is worth against new ones.
PRIOR_RESIDUAL_ROWS = 100.0

#: The covariance never grows beyond this multiple of the initial (identified) covariance.
DEFAULT_COVARIANCE_BOUND = 100.0


class RecursiveLeastSquares:
    """Recursive (instrumental-variable) least squares with exponential forgetting.

    Each :meth:`update` takes one frame of equations ``X·theta ≈ y``; the
    information of the past is multiplied by ``forgetting`` once per frame.
    ``noise_variance`` (the equations' residual variance s²) and
    ``correlation_time`` (in rows) fix the weight ``1/(s²·tau)`` of one equation
    relative to the prior (``theta``, ``covariance``), so that the covariance
    stays calibrated when the residuals are correlated in time.

    With ``covariance_bound`` the recursion is stabilised: each frame adds the
    information ``(1 - λ)·V₀⁻¹/bound`` at the current estimate, so in directions the
    data do not excite (poor excitation in station keeping) the covariance
    settles at ``bound·V₀`` instead of winding up, and the estimate stays where it is.
    The residual variance is tracked from the a-priori residuals with the same
    forgetting and scales the covariance only, never the estimate.

    While frozen (:meth:`freeze`) nothing is learnt and nothing forgotten: a
    drifting sensor is not absorbed into the model.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = np.column_stack([np.ones(400), rng.uniform(-1.0, 1.0, 400)])
    >>> y = x @ np.array([2.0, -1.0]) + 0.1 * rng.standard_normal(400)
    >>> rls = RecursiveLeastSquares(np.zeros(2), 100.0 * np.eye(2), noise_variance=0.01)
    >>> for frame in range(0, 400, 10):
    ...     rls.update(x[frame:frame + 10], y[frame:frame + 10])
    >>> np.round(rls.theta, 1).tolist()
    [2.0, -1.0]
    """

    def __init__(
        self,
        theta: FloatArray,
        covariance: FloatArray,
        *,
        noise_variance: float,
        correlation_time: float = 1.0,
        forgetting: float = DEFAULT_FORGETTING,
        covariance_bound: float | None = DEFAULT_COVARIANCE_BOUND,
    ) -> None:
        theta = np.array(theta, dtype=float)
        covariance = np.array(covariance, dtype=float)
        if theta.ndim != 1 or covariance.shape != (theta.size, theta.size):
            raise ConfigError(f"covariance must be {theta.size}×{theta.size}")
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(covariance))):
            raise ConfigError("theta and covariance must be finite")
        try:
            scale = np.linalg.cholesky((covariance + covariance.T) / 2.0)
        except np.linalg.LinAlgError:
            raise ConfigError("covariance must be positive definite") from None
        if not 0.0 < forgetting <= 1.0:
            raise ConfigError(f"forgetting must be in (0, 1], got {forgetting}")
        if not (math.isfinite(noise_variance) and noise_variance > 0.0):
            raise ConfigError(f"noise_variance must be positive, got {noise_variance}")
        if not correlation_time >= 1.0:
            raise ConfigError(f"correlation_time must be at least one row, got {correlation_time}")
        if covariance_bound is not None and not covariance_bound >= 1.0:
            raise ConfigError(f"covariance_bound must be at least 1, got {covariance_bound}")
        self.forgetting = float(forgetting)
        self.covariance_bound = covariance_bound
        count = theta.size
        self._origin = theta
        self._scale = scale
        self._reference_variance = float(noise_variance)
        self._weight = 1.0 / (float(noise_variance) * float(correlation_time))
        self._information = np.eye(count)
        self._vector = np.zeros(count)
        self._meat = np.eye(count)
        # The identified residual variance weighs as much as 100 new equations.
        self._residual_count = PRIOR_RESIDUAL_ROWS
        self._residual_sum = self._reference_variance * self._residual_count
        self._reason: str | None = None
        self._rows = 0

    @classmethod
    def from_model(
        cls,
        model: IdentifiedModel,
        *,
        correlation_time: float = 1.0,
        forgetting: float = DEFAULT_FORGETTING,
        covariance_bound: float | None = DEFAULT_COVARIANCE_BOUND,
    ) -> RecursiveLeastSquares:
        """Start from an identified model's parameters, covariance and residual variance."""
        return cls(
            model.theta,
            model.covariance,
            noise_variance=model.residual_variance,
            correlation_time=correlation_time,
            forgetting=forgetting,
            covariance_bound=covariance_bound,
        )

    @property
    def theta(self) -> FloatArray:
        """The current parameter estimate."""
        return np.asarray(self._origin + self._scale @ self._normalised_estimate(), dtype=float)

    @property
    def covariance(self) -> FloatArray:
        """The current parameter covariance (symmetric)."""
        inverse = np.linalg.inv(self._information)
        normalised = inverse @ self._meat @ inverse.T
        full = self._scale @ normalised @ self._scale.T
        ratio = self.noise_variance / self._reference_variance
        return np.asarray(ratio * (full + full.T) / 2.0, dtype=float)

    @property
    def noise_variance(self) -> float:
        """Residual variance of the equations, tracked with the same forgetting."""
        return self._residual_sum / self._residual_count

    @property
    def rows(self) -> int:
        """Equations learnt since the start."""
        return self._rows

    @property
    def frozen(self) -> bool:
        """True while learning is suspended."""
        return self._reason is not None

    @property
    def freeze_reason(self) -> str | None:
        """Why learning is suspended (``None`` when it is not)."""
        return self._reason

    def freeze(self, reason: str) -> None:
        """Suspend learning, e.g. while a sensor fault is suspected."""
        self._reason = str(reason) or "frozen"

    def unfreeze(self) -> None:
        """Resume learning."""
        self._reason = None

    def update(
        self, rows_X: FloatArray, rows_y: FloatArray, instruments: FloatArray | None = None
    ) -> None:
        """Learn one frame of equations ``rows_X·theta ≈ rows_y``; non-finite rows are skipped.

        ``instruments`` (the shape of ``rows_X``) turns the update into
        instrumental variables; without it, ordinary least squares.
        """
        if self.frozen:
            return
        x = np.atleast_2d(np.asarray(rows_X, dtype=float))
        y = np.asarray(rows_y, dtype=float).reshape(-1)
        z = x if instruments is None else np.atleast_2d(np.asarray(instruments, dtype=float))
        if x.shape[1] != self._origin.size or len(y) != len(x) or z.shape != x.shape:
            raise ValueError(
                f"expected rows of {self._origin.size} regressors with one target each, "
                f"got X {x.shape}, y {y.shape}, instruments {z.shape}"
            )
        finite = np.all(np.isfinite(x), axis=1) & np.isfinite(y) & np.all(np.isfinite(z), axis=1)
        x, y, z = x[finite], y[finite], z[finite]
        if len(y) == 0:
            return
        # The a-priori residual also carries the estimate's error, x·V·xᵀ: take it out.
        residual = y - x @ self.theta
        spread = np.einsum("ij,jk,ik->i", x, self.covariance, x)
        variance = self.noise_variance
        shrink = variance / (variance + spread)
        estimate = self._normalised_estimate()
        lam = self.forgetting
        floor = 0.0 if self.covariance_bound is None else (1.0 - lam) / self.covariance_bound
        x_n = x @ self._scale
        z_n = z @ self._scale
        target = y - x @ self._origin
        w = self._weight
        self._information = lam * self._information + floor * np.eye(len(estimate))
        self._information += w * (z_n.T @ x_n)
        self._vector = lam * self._vector + floor * estimate + w * (z_n.T @ target)
        self._meat = lam * self._meat + floor * np.eye(len(estimate)) + w * (z_n.T @ z_n)
        self._meat = (self._meat + self._meat.T) / 2.0
        self._residual_sum = lam * self._residual_sum + float(shrink @ residual**2)
        self._residual_count = lam * self._residual_count + len(y)
        self._rows += len(y)

    def as_model(self, base: IdentifiedModel) -> IdentifiedModel:
        """A copy of ``base`` with the current parameters and covariance."""
        if len(base.theta) != self._origin.size:
            raise ValueError(
                f"the model has {len(base.theta)} parameters, the estimator {self._origin.size}"
            )
        return replace(base, theta=self.theta, covariance=self.covariance)

    def state(self) -> dict[str, Any]:
        """The estimator's memory, JSON-ready, for checkpoints (see :meth:`restore`)."""
        return {
            "format": STATE_FORMAT,
            "origin": self._origin.tolist(),
            "scale": self._scale.tolist(),
            "reference_variance": self._reference_variance,
            "weight": self._weight,
            "information": self._information.tolist(),
            "vector": self._vector.tolist(),
            "meat": self._meat.tolist(),
            "residual_sum": self._residual_sum,
            "residual_count": self._residual_count,
            "frozen": self._reason,
            "rows": self._rows,
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`state`; ``forgetting`` and ``covariance_bound`` stay this one's."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a recursive least-squares state (format {STATE_FORMAT!r})")
        count = self._origin.size
        origin = np.array(state["origin"], dtype=float)
        matrices = [np.array(state[k], dtype=float) for k in ("scale", "information", "meat")]
        vector = np.array(state["vector"], dtype=float)
        if origin.shape != (count,) or vector.shape != (count,) or any(
            m.shape != (count, count) for m in matrices
        ):
            raise ValueError(f"the state is not one of {count} parameters")
        self._origin, self._vector = origin, vector
        self._scale, self._information, self._meat = matrices
        self._reference_variance = float(state["reference_variance"])
        self._weight = float(state["weight"])
        self._residual_sum = float(state["residual_sum"])
        self._residual_count = float(state["residual_count"])
        reason = state["frozen"]
        self._reason = None if reason is None else str(reason)
        self._rows = int(state["rows"])

    def _normalised_estimate(self) -> FloatArray:
        return np.asarray(np.linalg.solve(self._information, self._vector), dtype=float)


class OnlineIdentifier:
    """Keep a system's model identified on line from consecutive table chunks.

    Each chunk (the system's columns, sample-aligned, continuing the previous
    one) yields the equations of :func:`~dpfdi.identify.identify` for its samples;
    they are learnt in frames of ``frame`` seconds, one :meth:`RecursiveLeastSquares.update`
    each. The last samples of a chunk are kept until the next one arrives, so the
    filters see an unbroken record and every sample gives its equations exactly
    once, whatever the chunk length. Equations whose filter window reaches a
    missing (NaN) input are skipped.

    The residual correlation time that weighs the equations is the one the
    identification calibrated for the pair of groups the equations compare
    (``1/sum(g²)`` of the smoother when the model has no such calibration).

    >>> from dpfdi.identify import identify
    >>> from dpfdi.plant import StationKeeping, StepTest, simulate
    >>> from dpfdi.redundancy.system import THRUSTER
    >>> from dpfdi.sensors import measure
    >>> model = identify(measure(simulate(StepTest(), 600.0), seed=1))
    >>> online = OnlineIdentifier(THRUSTER, model)
    >>> online.update(measure(simulate(StationKeeping(), 120.0), seed=2))
    >>> online.estimator.rows, round(online.time, 1)
    (1170, 118.0)
    """

    def __init__(
        self,
        system: System,
        model: IdentifiedModel,
        *,
        forgetting: float = DEFAULT_FORGETTING,
        frame: float = 1.0,
        covariance_bound: float | None = DEFAULT_COVARIANCE_BOUND,
    ) -> None:
        if model.parameter_names != system.parameter_names:
            raise ConfigError(
                f"the model (parameters {', '.join(model.parameter_names)}) does not belong "
                f"to the system {system.name!r}"
            )
        self.frame_samples = int(round(frame * model.sample_rate))
        if self.frame_samples < 1:
            raise ConfigError(f"frame must be at least one sample, got {frame} s")
        self.system = system
        self.model = model
        self._groups = _first_group_of_each_function(system)
        if len(self._groups) < 2:
            raise ConfigError("on-line identification needs at least two model functions")
        twins = [system.twin_group(g) for g in self._groups]
        devices = {d for g in [*self._groups, *twins] if g is not None for d in g.devices}
        self._columns = ["time", *sorted(devices)]
        self._smoother = model.smoother
        self.estimator = RecursiveLeastSquares.from_model(
            model,
            correlation_time=self._correlation_time(),
            forgetting=forgetting,
            covariance_bound=covariance_bound,
        )
        self._tail = pd.DataFrame({column: np.zeros(0) for column in self._columns})
        self._time = math.nan

    @property
    def theta(self) -> FloatArray:
        """The current parameter estimate."""
        return self.estimator.theta

    @property
    def covariance(self) -> FloatArray:
        """The current parameter covariance."""
        return self.estimator.covariance

    @property
    def time(self) -> float:
        """Time of the last sample whose equations were processed (NaN before the first)."""
        return self._time

    @property
    def frozen(self) -> bool:
        """True while learning is suspended."""
        return self.estimator.frozen

    def freeze(self, reason: str) -> None:
        """Suspend learning; chunks still pass, their equations are discarded."""
        self.estimator.freeze(reason)

    def unfreeze(self) -> None:
        """Resume learning with the next frame."""
        self.estimator.unfreeze()

    def as_model(self) -> IdentifiedModel:
        """The initial model with the current parameters and covariance."""
        return self.estimator.as_model(self.model)

    def update(self, chunk: pd.DataFrame, source: str = "<chunk>") -> None:
        """Learn from the next chunk of samples."""
        missing = [c for c in self._columns if c not in chunk.columns]
        if missing:
            raise InputDataError(source, f"missing columns {', '.join(missing)}")
        new = chunk[self._columns].astype(float)
        buffer = pd.concat([self._tail, new], ignore_index=True) if len(self._tail) else new
        buffer = buffer.reset_index(drop=True)
        margin = self._smoother.margin
        frames = (len(buffer) - 2 * margin) // self.frame_samples
        if frames < 1:
            self._tail = buffer
            return
        used = frames * self.frame_samples
        window = buffer.iloc[: used + 2 * margin].reset_index(drop=True)
        x, y, z = _stacked_equations(window, self.system, self._groups, self._smoother)
        blocks = len(self._groups) - 1
        count = x.shape[1]
        x = x.reshape(blocks, used, count)
        y = y.reshape(blocks, used)
        z = x if z is None else z.reshape(blocks, used, count)
        for start in range(0, used, self.frame_samples):
            rows = slice(start, start + self.frame_samples)
            self.estimator.update(
                x[:, rows].reshape(-1, count), y[:, rows].reshape(-1), z[:, rows].reshape(-1, count)
            )
        self._time = float(window["time"].iloc[margin + used - 1])
        self._tail = buffer.iloc[used:].reset_index(drop=True)

    def state(self) -> dict[str, Any]:
        """The estimator's memory and the samples kept for the next chunk, JSON-ready."""
        tail = {
            column: [None if math.isnan(v) else v for v in self._tail[column].tolist()]
            for column in self._columns
        }
        time = None if math.isnan(self._time) else self._time
        return {"estimator": self.estimator.state(), "tail": tail, "time": time}

    def restore(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`state`."""
        self.estimator.restore(state["estimator"])
        tail = state["tail"]
        self._tail = pd.DataFrame(
            {c: np.array([math.nan if v is None else v for v in tail[c]], float)
             for c in self._columns}
        )
        self._time = math.nan if state["time"] is None else float(state["time"])

    def _correlation_time(self) -> float:
        reference = self._groups[0].name
        times = []
        for group in self._groups[1:]:
            try:
                times.append(self.model.pair(reference, group.name).correlation_time)
            except KeyError:
                times.append(1.0 / self._smoother.smoothing_gain)
        return max(1.0, *times)
