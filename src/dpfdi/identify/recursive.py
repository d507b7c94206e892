"""On-line identification: recursive least squares on the stacked equations.

:class:`RecursiveLeastSquares` keeps the estimate of :func:`~dpfdi.identify.identify`
up to date from new data, frame by frame, so that a slow change of the plant
(propeller fouling raising K_Q) is tracked. :class:`OnlineIdentifier` builds the
frames from table chunks with the same equations (8)–(10) as the batch
identification: ``X·theta = y``, one block of rows per model function compared
with the first, each set of instruments serving as instrumental variables for
the equations of its twins.

Forgetting is a random walk of each parameter, not the classical ``P/λ``: on the
thruster's nearly collinear regressors (at one operating point ``R_a·I²``,
``n²`` and ``n³`` move together) ``P/λ`` inflates the covariance along its own
long axis, and a K_Q ramp of +10 % came out as ``R_a`` +400 % and every reactive
parameter −10 % (also in the exact exponentially weighted batch estimate: it is
the method, not rounding). A random walk of equal *relative* size for every
parameter makes the change that explains the data with the smallest relative
changes the estimate: +10 % on the load term.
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
    "DEFAULT_DRIFT",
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

    >>> round(forgetting_for_memory(1800.0), 6)
    0.999444
    """
    if not 0.0 < frame <= memory:
        raise ConfigError(f"memory ({memory} s) must be at least one frame ({frame} s)")
    return 1.0 - frame / memory


#: One frame per second and a memory of 30 min: over 30 min a parameter may drift by
#: :data:`DEFAULT_DRIFT`, which follows fouling of 10 % per hour without lag.
DEFAULT_FORGETTING = forgetting_for_memory(1800.0)

#: Relative standard deviation of each parameter's random walk over one memory.
DEFAULT_DRIFT = 0.10

#: Largest relative standard deviation of any combination of parameters: the eigenvalues of
#: ``diag(theta₀)⁻¹·P·diag(theta₀)⁻¹`` are clipped to its square, so that directions the data
#: do not excite (astern in station keeping) do not wind up.
DEFAULT_COVARIANCE_BOUND = 0.5

#: How many equations the identified residual variance and correlation are worth.
PRIOR_ROWS = 100.0


class RecursiveLeastSquares:
    """Recursive (instrumental-variable) least squares that tracks drifting parameters.

    Each :meth:`update` takes one frame of equations ``X·theta ≈ y`` and, when
    the system has twin instruments, the same equations ``X'·theta ≈ y'`` built
    from the twins. Before each frame the covariance grows by the random walk
    ``(1 - λ)·diag(drift·|theta₀|)²``: over one memory, ``1/(1 - λ)`` frames, a
    parameter may move by ``drift`` (relative, one standard deviation). The frame
    is then learnt in information form, ``B += w·(X'ᵀX + XᵀX')/2``,
    ``theta += B⁻¹·w·(X'ᵀ(y - X·theta) + Xᵀ(y' - X'·theta))/2``: each set of
    instruments is the other's instrumental variables, so regressor noise does
    not bias the estimate and ``B`` stays symmetric. The covariance is propagated
    in sandwich form with the meat ``w·(X'ᵀX' + XᵀX)/2``, which counts the
    instruments' own noise, then symmetrised; its eigenvalues relative to the
    parameters' magnitudes are clipped to ``covariance_bound²``.

    The weight ``w = 1/(s²·tau)`` uses the residual variance ``s²`` of the
    averaged equation and its integrated correlation time ``tau`` (Bartlett
    window of ``correlation_lags`` rows), both tracked from the a-priori
    residuals with the same forgetting; ``noise_variance`` and
    ``correlation_time`` are their prior values. While frozen (:meth:`freeze`)
    nothing is learnt and nothing forgotten: a drifting sensor is not absorbed.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = np.column_stack([np.ones(400), rng.uniform(-1.0, 1.0, 400)])
    >>> y = x @ np.array([2.0, -1.0]) + 0.1 * rng.standard_normal(400)
    >>> rls = RecursiveLeastSquares(np.ones(2), np.eye(2), noise_variance=0.01)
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
        correlation_lags: int = 0,
        forgetting: float = DEFAULT_FORGETTING,
        drift: float = DEFAULT_DRIFT,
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
        if not (math.isfinite(drift) and drift >= 0.0):
            raise ConfigError(f"drift must be zero or positive, got {drift}")
        if not (math.isfinite(noise_variance) and noise_variance > 0.0):
            raise ConfigError(f"noise_variance must be positive, got {noise_variance}")
        if not 1.0 <= correlation_time < math.inf:
            raise ConfigError(f"correlation_time must be at least one row, got {correlation_time}")
        if correlation_lags < 0:
            raise ConfigError(f"correlation_lags must not be negative, got {correlation_lags}")
        if covariance_bound is not None and not 0.0 < covariance_bound < math.inf:
            raise ConfigError(f"covariance_bound must be positive, got {covariance_bound}")
        self.forgetting = float(forgetting)
        self.drift = float(drift)
        self.covariance_bound = covariance_bound
        self.correlation_lags = int(correlation_lags)
        count = theta.size
        self._origin, self._scale = theta, scale
        self._estimate = np.zeros(count)
        self._gain = np.eye(count)  # B⁻¹ in coordinates whitened by the initial covariance
        self._normalised = np.eye(count)  # the covariance, same coordinates
        # Prior lag sums: variance s², and a flat correlation whose Bartlett sum gives tau.
        window = self._window()
        flat = (correlation_time - 1.0) / (2.0 * window.sum()) if window.size else 0.0
        self._lag_sums = noise_variance * PRIOR_ROWS * np.r_[1.0, np.full(window.size, flat)]
        self._lag_counts = np.full(window.size + 1, PRIOR_ROWS)
        self._history = np.full((1, self.correlation_lags), np.nan)
        self._prior_variance = float(noise_variance)
        self._weight = 1.0 / (float(noise_variance) * float(correlation_time))
        self._reason: str | None = None
        self._rows = 0
        self._walk = self._random_walk()

    @classmethod
    def from_model(
        cls,
        model: IdentifiedModel,
        *,
        correlation_time: float = 1.0,
        correlation_lags: int = 0,
        forgetting: float = DEFAULT_FORGETTING,
        drift: float = DEFAULT_DRIFT,
        covariance_bound: float | None = DEFAULT_COVARIANCE_BOUND,
    ) -> RecursiveLeastSquares:
        """Start from an identified model's parameters, covariance and residual variance."""
        return cls(
            model.theta, model.covariance, noise_variance=model.residual_variance,
            correlation_time=correlation_time, correlation_lags=correlation_lags,
            forgetting=forgetting, drift=drift, covariance_bound=covariance_bound,
        )

    @property
    def theta(self) -> FloatArray:
        """The current parameter estimate."""
        return np.asarray(self._origin + self._scale @ self._estimate, dtype=float)

    @property
    def covariance(self) -> FloatArray:
        """The current parameter covariance (symmetric)."""
        full = self._scale @ self._normalised @ self._scale.T
        return np.asarray((full + full.T) / 2.0, dtype=float)

    @property
    def noise_variance(self) -> float:
        """Residual variance of one (averaged) equation."""
        return max(float(self._lag_sums[0] / self._lag_counts[0]), 1e-12 * self._prior_variance)

    @property
    def correlation_time(self) -> float:
        """Integrated correlation time of the residuals, in rows (Bartlett window)."""
        rho = self._lag_sums[1:] / self._lag_counts[1:] / self.noise_variance
        return max(1.0, 1.0 + 2.0 * float(self._window() @ rho))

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
        self,
        rows_X: FloatArray,
        rows_y: FloatArray,
        twin_rows_X: FloatArray | None = None,
        twin_rows_y: FloatArray | None = None,
        *,
        series: int = 1,
    ) -> None:
        """Learn one frame of equations ``rows_X·theta ≈ rows_y``; non-finite rows are skipped.

        ``twin_rows_X``, ``twin_rows_y``: the same equations from the twin
        instruments (both or neither); without them, ordinary least squares.
        ``series``: the rows are that many consecutive time series of equal
        length (one per block of equations), each continuing the previous frame's.
        """
        if self.frozen:
            return
        if (twin_rows_X is None) != (twin_rows_y is None):
            raise ValueError("give both twin_rows_X and twin_rows_y, or neither")
        x = np.atleast_2d(np.asarray(rows_X, dtype=float))
        y = np.asarray(rows_y, dtype=float).reshape(-1)
        z = x if twin_rows_X is None else np.atleast_2d(np.asarray(twin_rows_X, dtype=float))
        y_z = y if twin_rows_y is None else np.asarray(twin_rows_y, dtype=float).reshape(-1)
        shapes = (x.shape[1] == self._origin.size, z.shape == x.shape, len(x) % series == 0)
        if not all(shapes) or not len(y) == len(y_z) == len(x):
            raise ValueError(
                f"expected {series} series of rows of {self._origin.size} regressors, got "
                f"X {x.shape}, y {y.shape}, twin X {z.shape}, twin y {y_z.shape}"
            )
        finite = np.isfinite(x).all(axis=1) & np.isfinite(z).all(axis=1)
        finite &= np.isfinite(y) & np.isfinite(y_z)
        if not finite.any():
            return
        self._gain = self._bounded(self._gain + self._walk)
        predicted = self._bounded(self._normalised + self._walk)
        theta = self.theta
        residual = np.where(finite, (y - x @ theta + y_z - z @ theta) / 2.0, np.nan)
        average = ((x + z)[finite] / 2.0) @ self._scale
        spread = float(np.mean(np.einsum("ij,jk,ik->i", average, predicted, average)))
        self._track_noise(residual, spread, series)
        x, y, z, y_z = x[finite], y[finite], z[finite], y_z[finite]
        w = self._weight
        x_n, z_n = x @ self._scale, z @ self._scale
        prior = np.linalg.inv(self._gain)
        gain = self._bounded(prior + w * (z_n.T @ x_n + x_n.T @ z_n) / 2.0, information=True)
        # The score's spread: the weighted equations' long-run variance is w·s²·tau, not 1/w.
        long_run = w * self.noise_variance * self.correlation_time
        meat = long_run * w * (z_n.T @ z_n + x_n.T @ x_n) / 2.0
        covariance = gain @ (prior @ predicted @ prior + meat) @ gain
        score = w * (z_n.T @ (y - x @ theta) + x_n.T @ (y_z - z @ theta)) / 2.0
        self._estimate = self._estimate + gain @ score
        self._gain = gain
        self._normalised = self._bounded((covariance + covariance.T) / 2.0)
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
        arrays = {name: getattr(self, f"_{name}") for name in _STATE_ARRAYS}
        history = [[None if math.isnan(v) else v for v in row] for row in self._history.tolist()]
        return {
            "format": STATE_FORMAT,
            **{name: value.tolist() for name, value in arrays.items()},
            "history": history,
            "frozen": self._reason,
            "rows": self._rows,
        }

    def restore(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`state`; the constructor's parameters stay this estimator's."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a recursive least-squares state (format {STATE_FORMAT!r})")
        arrays = {name: np.array(state[name], dtype=float) for name in _STATE_ARRAYS}
        for name, value in arrays.items():
            if value.shape != getattr(self, f"_{name}").shape:
                raise ValueError(f"the state's {name!r} does not fit this estimator")
        for name, value in arrays.items():
            setattr(self, f"_{name}", value)
        rows = [[math.nan if v is None else v for v in row] for row in state["history"]]
        self._history = np.array(rows, dtype=float).reshape(-1, self.correlation_lags)
        self._reason = None if state["frozen"] is None else str(state["frozen"])
        self._rows = int(state["rows"])
        self._walk = self._random_walk()

    def _window(self) -> FloatArray:
        lags = np.arange(1, self.correlation_lags + 1)
        return np.asarray(1.0 - lags / (self.correlation_lags + 1.0), dtype=float)

    def _random_walk(self) -> FloatArray:
        """Covariance growth per frame, in the coordinates whitened by the initial covariance."""
        size = np.maximum(np.abs(self._origin), np.sqrt(np.sum(self._scale**2, axis=1)))
        self._relative = self._scale / size[:, None]  # whitened → relative coordinates
        inverse = np.linalg.inv(self._scale)
        walk = (1.0 - self.forgetting) * (inverse * (self.drift * size) ** 2) @ inverse.T
        return np.asarray((walk + walk.T) / 2.0, dtype=float)

    def _track_noise(self, residual: FloatArray, spread: float, series: int) -> None:
        """Forgetting sums of the residuals' lag products, less the estimate error's share."""
        lags = self.correlation_lags
        if self._history.shape[0] != series:
            self._history = np.full((series, lags), np.nan)
        joined = np.concatenate([self._history, residual.reshape(series, -1)], axis=1)
        known = np.isfinite(joined)
        values = np.where(known, joined, 0.0)
        new = joined.shape[1] - lags
        products = np.array([np.sum(values[:, lags:] * values[:, lags - k : lags - k + new])
                             for k in range(lags + 1)])
        counts = np.array([np.sum(known[:, lags:] & known[:, lags - k : lags - k + new])
                           for k in range(lags + 1)], dtype=float)
        self._history = joined[:, new:]
        # The a-priori residual holds x·(theta - theta_true), nearly the same at every lag; a
        # frame where that share dominates (a vague start) says little about the noise.
        if counts[0] == 0 or spread > 0.5 * products[0] / counts[0]:
            return
        self._lag_sums = self.forgetting * self._lag_sums + products - spread * counts
        self._lag_counts = self.forgetting * self._lag_counts + counts

    def _bounded(self, matrix: FloatArray, *, information: bool = False) -> FloatArray:
        """The covariance (or inverse ``information``) with its relative eigenvalues clipped.

        A direction of negative information (an unfrozen faulty sensor makes the
        twins' equations disagree) is taken as one without information.
        """
        r = self._relative
        if information:
            relative = np.linalg.solve(r, np.linalg.solve(r, matrix).T)
        else:
            relative = r @ matrix @ r.T
        values, vectors = np.linalg.eigh((relative + relative.T) / 2.0)
        if information:
            values = np.divide(1.0, values, out=np.full_like(values, np.inf), where=values > 0)
        finite = values[np.isfinite(values)]
        largest = float(finite.max()) if finite.size else 1.0
        high = largest if self.covariance_bound is None else self.covariance_bound**2
        values = np.clip(np.where(np.isfinite(values), values, high), 1e-14 * largest, high)
        back = np.linalg.solve(r, vectors)
        return np.asarray((back * values) @ back.T, dtype=float)

_STATE_ARRAYS = ("origin", "scale", "estimate", "gain", "normalised", "lag_sums", "lag_counts")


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
        frame: float = 1.0,
        forgetting: float = DEFAULT_FORGETTING,
        drift: float = DEFAULT_DRIFT,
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
        self._twins = [t for t in twins if t is not None] if None not in twins else []
        devices = {d for g in [*self._groups, *self._twins] for d in g.devices}
        self._columns = ["time", *sorted(devices)]
        self._smoother = model.smoother
        self.estimator = RecursiveLeastSquares.from_model(
            model,
            correlation_time=self._correlation_time(),
            correlation_lags=4 * self._smoother.margin,
            forgetting=forgetting,
            drift=drift,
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
        sets = [_stacked_equations(window, self.system, self._groups, self._smoother)[:2]]
        if self._twins:
            sets.append(_stacked_equations(window, self.system, self._twins, self._smoother)[:2])
        blocks = len(self._groups) - 1
        count = len(self.system.parameter_names)
        frames_of = [
            (x.reshape(blocks, used, count), y.reshape(blocks, used)) for x, y in sets
        ]
        for start in range(0, used, self.frame_samples):
            rows = slice(start, start + self.frame_samples)
            equations: list[FloatArray] = []
            for x, y in frames_of:
                equations += [x[:, rows].reshape(-1, count), y[:, rows].reshape(-1)]
            self.estimator.update(*equations, series=blocks)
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
