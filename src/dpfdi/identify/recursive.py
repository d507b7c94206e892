"""On-line identification: recursive least squares on the stacked equations (8)–(10).

:class:`~dpfdi.identify.online.OnlineIdentifier` builds, chunk by chunk, the equations
of :func:`~dpfdi.identify.identify` from the primary instruments and from their twins;
:class:`RecursiveLeastSquares` learns them frame by frame, each set of instruments
the other's instrumental variables. Forgetting is a random walk of every parameter
of the same *relative* size, not ``P/λ``: at one operating point ``R_a·I²``, ``n²`` and
``n³`` move together, ``P/λ`` inflates the covariance along that long axis, and a K_Q
ramp of +10 % came out as ``R_a`` +400 % (steps) to +2000 % (station keeping), as
the exact exponentially weighted batch estimate does (the method, not rounding).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError
from dpfdi.identify.model import IdentifiedModel

__all__ = ["DEFAULT_COVARIANCE_BOUND", "DEFAULT_DRIFT", "DEFAULT_FORGETTING", "DEFAULT_GATE",
           "RecursiveLeastSquares", "forgetting_for_memory"]

FloatArray = NDArray[np.float64]
STATE_FORMAT = "dpfdi-rls/1"  #: identifier and version of RecursiveLeastSquares.get_state()


def forgetting_for_memory(memory: float, frame: float = 1.0) -> float:
    """Forgetting factor ``λ = 1 - frame/memory`` for a memory of ``memory`` seconds.

    >>> round(forgetting_for_memory(1800.0), 6)
    0.999444
    """
    if not 0.0 < frame <= memory:
        raise ConfigError(f"memory ({memory} s) must be at least one frame ({frame} s)")
    return 1.0 - frame / memory


#: Frames of 1 s and a memory of 30 min, over which a parameter may drift by DEFAULT_DRIFT:
#: fouling of 10 % per hour is followed without lag; the noise level has the same memory.
DEFAULT_FORGETTING = forgetting_for_memory(1800.0)

#: Relative standard deviation of each parameter's random walk over one memory.
DEFAULT_DRIFT = 0.10

#: Largest relative standard deviation of any combination of parameters: what the data do
#: not excite (astern in station keeping) does not wind up.
DEFAULT_COVARIANCE_BOUND = 0.5

#: Frames whose two sets of equations disagree by more standard deviations are not learnt.
DEFAULT_GATE = 6.0

#: Per frame, the weight of the past in the averaged information that sets the gain.
GAIN_MEMORY = 0.9


class RecursiveLeastSquares:
    """Recursive instrumental-variable least squares that tracks drifting parameters.

    Each :meth:`update` learns a frame of equations ``X·theta ≈ y`` and the same
    from the twin instruments, ``X'·theta ≈ y'``. The covariance ``P`` first grows
    by the random walk ``(1 - λ)·diag(drift·theta₀)²`` (a parameter may move by
    ``drift``, relative, one per parameter or one for all, over one memory of
    ``1/(1 - λ)`` frames); then, with
    ``w = 1/(s₀²·tau)`` (``noise_variance``, ``correlation_time`` in rows) and
    ``B = w·(X'ᵀX + XᵀX')/2``, ``theta += (P⁻¹ + B̄)⁻¹·w·(X'ᵀ(y - X·theta) +
    Xᵀ(y' - X'·theta))/2``: regressor noise does not bias it. ``B̄`` averages ``B``
    over ten frames (a frame's own shares its score's noise and biased weak directions
    by 4 standard deviations in an hour). ``P`` follows in Joseph form with the meat
    ``w²·s²·tau·(X'ᵀX' + XᵀX)/2``, ``s²`` tracked on the half difference of the two
    sets' residuals (free of the estimate); ``diag(theta₀)⁻¹·P·diag(theta₀)⁻¹`` keeps
    its eigenvalues below ``covariance_bound²``. Frames whose sets disagree by more
    than ``gate`` standard deviations are not learnt (an unfrozen drifting sensor
    would make the recursion diverge); while frozen nothing is learnt or forgotten.
    With ``common_error`` the meat's ``s²`` is tracked on the two sets' *mean*
    residual instead: the equation error a disturbance common to both sets adds
    (an unmeasured load), which their difference does not see; the gate stays on
    the difference.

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
        self, theta: FloatArray, covariance: FloatArray, *, noise_variance: float,
        correlation_time: float = 1.0, forgetting: float = DEFAULT_FORGETTING,
        drift: float | FloatArray = DEFAULT_DRIFT,
        covariance_bound: float | None = DEFAULT_COVARIANCE_BOUND,
        gate: float | None = DEFAULT_GATE, common_error: bool = False,
    ) -> None:
        theta, covariance = np.array(theta, dtype=float), np.array(covariance, dtype=float)
        if theta.ndim != 1 or covariance.shape != (theta.size, theta.size):
            raise ConfigError(f"covariance must be {theta.size}×{theta.size}")
        try:
            scale = np.linalg.cholesky((covariance + covariance.T) / 2.0)
        except np.linalg.LinAlgError:
            raise ConfigError("covariance must be positive definite") from None
        checks = {
            "theta": bool(np.all(np.isfinite(theta))),
            "forgetting": 0.0 < forgetting <= 1.0,
            "drift": np.size(drift) in (1, theta.size) and bool(np.all(np.isfinite(drift)))
            and bool(np.all(np.asarray(drift) >= 0.0)),
            "noise_variance": 0.0 < noise_variance < math.inf,
            "correlation_time": 1.0 <= correlation_time < math.inf,
            "covariance_bound": covariance_bound is None or 0.0 < covariance_bound < math.inf,
            "gate": gate is None or 0.0 < gate < math.inf,
        }
        for name, valid in checks.items():
            if not valid:
                raise ConfigError(f"invalid {name}: {locals()[name]!r}")
        self.forgetting = float(forgetting)
        self.drift = np.broadcast_to(np.asarray(drift, dtype=float), theta.shape).copy()
        self.covariance_bound, self.gate = covariance_bound, gate
        self.correlation_time = float(correlation_time)
        self._weight = 1.0 / (float(noise_variance) * self.correlation_time)
        self._origin, self._scale = theta, scale
        count = theta.size
        self._estimate = np.zeros(count)  # coordinates whitened by the initial covariance
        self._gain, self._error = np.eye(count), np.eye(count)  # (P⁻¹ + B̄)⁻¹ and P
        self._average = np.zeros((count, count))  # B̄
        self._noise = np.array([noise_variance, 1.0]) * 100.0  # squares, rows: prior of 100
        self.common_error = bool(common_error)
        self._common = self._noise.copy()  # the same on the sets' mean residual
        self._reason: str | None = None
        self._rows, self._rejected = 0, 0
        self._walk = self._random_walk()

    @classmethod
    def from_model(
        cls, model: IdentifiedModel, *, twins: bool = True, **options: Any
    ) -> RecursiveLeastSquares:
        """Start from a model's parameters and covariance; with ``twins``, the equations are
        averaged over two independent sets (half the variance). ``options``: as above."""
        variance = model.residual_variance / (2.0 if twins else 1.0)
        return cls(model.theta, model.covariance, noise_variance=variance, **options)

    @property
    def theta(self) -> FloatArray:
        """The current parameter estimate."""
        return np.asarray(self._origin + self._scale @ self._estimate, dtype=float)

    @property
    def covariance(self) -> FloatArray:
        """The current parameter covariance (symmetric)."""
        full = self._scale @ self._error @ self._scale.T
        return np.asarray((full + full.T) / 2.0, dtype=float)

    @property
    def noise_variance(self) -> float:
        """Residual variance of one (averaged) equation, tracked with the forgetting: on the
        sets' half difference, or with ``common_error`` on their mean residual."""
        level = self._common if self.common_error else self._noise
        return float(level[0] / level[1])

    @property
    def twin_noise_variance(self) -> float:
        """The same on the sets' half difference alone (what the gate compares with)."""
        return float(self._noise[0] / self._noise[1])

    @property
    def rows(self) -> int:
        """Equations learnt since the start."""
        return self._rows

    @property
    def rejected_frames(self) -> int:
        """Frames not learnt: the two sets of equations disagreed beyond the gate."""
        return self._rejected

    @property
    def frozen(self) -> str | None:
        """Why learning is suspended, ``None`` while it is not."""
        return self._reason

    def freeze(self, reason: str) -> None:
        """Suspend learning, e.g. while a sensor fault is suspected."""
        self._reason = str(reason) or "frozen"

    def unfreeze(self) -> None:
        """Resume learning."""
        self._reason = None

    def update(
        self, rows_X: FloatArray, rows_y: FloatArray, twin_rows_X: FloatArray | None = None,
        twin_rows_y: FloatArray | None = None, *, series: int = 1,
    ) -> None:
        """Learn a frame of equations, and the twins' (both or neither: else least squares at
        the prior noise), as ``series`` series of equal length; non-finite rows are skipped."""
        if self._reason is not None:
            return
        if (twin_rows_X is None) != (twin_rows_y is None):
            raise ValueError("give both twin_rows_X and twin_rows_y, or neither")
        x, y = np.atleast_2d(np.asarray(rows_X, float)), np.asarray(rows_y, float).reshape(-1)
        z = x if twin_rows_X is None else np.atleast_2d(np.asarray(twin_rows_X, float))
        y_z = y if twin_rows_y is None else np.asarray(twin_rows_y, float).reshape(-1)
        if x.shape[1] != self._origin.size or z.shape != x.shape or len(x) % series or not (
            len(y) == len(y_z) == len(x)
        ):
            raise ValueError(f"expected {series} series of rows of {self._origin.size} "
                             f"regressors, got X {x.shape}, y {y.shape}, twin X {z.shape}")
        theta = self.theta
        residual, twin_residual = y - x @ theta, y_z - z @ theta
        finite = np.isfinite(x).all(axis=1) & np.isfinite(z).all(axis=1)
        finite &= np.isfinite(residual) & np.isfinite(twin_residual)
        if not finite.any():
            return
        if z is not x and not self._learn_noise((residual - twin_residual) / 2.0, finite, series):
            self._rejected += 1
            return
        x, z, residual, twin_residual = (a[finite] for a in (x, z, residual, twin_residual))
        common = (residual + twin_residual) / 2.0
        self._common = self.forgetting * self._common + [np.sum(common**2), len(common)]
        w = self._weight
        x_n, z_n = x @ self._scale, z @ self._scale
        prior = np.linalg.inv(self._bounded(self._gain + self._walk))
        predicted = self._bounded(self._error + self._walk)
        frame = w * (z_n.T @ x_n + x_n.T @ z_n) / 2.0
        start = not self._average.any()
        self._average = frame if start else GAIN_MEMORY * self._average + (1 - GAIN_MEMORY) * frame
        gain = self._bounded(prior + self._average, information=True)
        if np.max(np.linalg.eigvals(gain @ frame).real) > 1.0:  # would not contract: vague start
            gain = self._bounded(prior + frame, information=True)
        meat = w * self.noise_variance * self.correlation_time * w * (z_n.T @ z_n + x_n.T @ x_n)
        score = w * (z_n.T @ residual + x_n.T @ twin_residual) / 2.0
        keep = np.eye(len(score)) - gain @ frame
        self._estimate = self._estimate + gain @ score
        self._error = self._bounded(keep @ predicted @ keep.T + gain @ (meat / 2.0) @ gain)
        self._gain = gain
        self._rows += len(residual)

    def as_model(self, base: IdentifiedModel) -> IdentifiedModel:
        """A copy of ``base`` with the current parameters and covariance."""
        if len(base.theta) != self._origin.size:
            raise ValueError(f"the model has {len(base.theta)} parameters, not {self._origin.size}")
        return replace(base, theta=self.theta, covariance=self.covariance)

    def get_state(self) -> dict[str, Any]:
        """The estimator's memory, JSON-ready, for checkpoints (see :meth:`set_state`)."""
        arrays = {name: getattr(self, f"_{name}").tolist() for name in _STATE_ARRAYS}
        counts = {"rows": self._rows, "rejected": self._rejected}
        return {"format": STATE_FORMAT, **arrays, **counts, "frozen": self._reason}

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state`; the constructor's parameters stay this estimator's."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a recursive least-squares state (format {STATE_FORMAT!r})")
        # A state written before the mean residual was tracked starts it from the difference's.
        arrays = {name: np.array(state.get(name, state["noise"]), dtype=float)
                  for name in _STATE_ARRAYS}
        for name, value in arrays.items():
            if value.shape != getattr(self, f"_{name}").shape:
                raise ValueError(f"the state's {name!r} does not fit this estimator")
            setattr(self, f"_{name}", value)
        self._reason = None if state["frozen"] is None else str(state["frozen"])
        self._rows, self._rejected = int(state["rows"]), int(state["rejected"])
        self._walk = self._random_walk()

    def _random_walk(self) -> FloatArray:
        """Covariance growth per frame, in the coordinates whitened by the initial covariance."""
        size = np.maximum(np.abs(self._origin), np.sqrt(np.sum(self._scale**2, axis=1)))
        self._relative = self._scale / size[:, None]  # whitened → relative coordinates
        inverse = np.linalg.inv(self._scale)
        walk = (1.0 - self.forgetting) * (inverse * (self.drift * size) ** 2) @ inverse.T
        return np.asarray((walk + walk.T) / 2.0, dtype=float)

    def _learn_noise(self, difference: FloatArray, finite: NDArray[np.bool_], series: int) -> bool:
        """Gate the frame on the sets' disagreement; if it passes, learn the noise level."""
        values = np.where(finite, difference, 0.0).reshape(series, -1)
        rows = np.maximum(finite.reshape(series, -1).sum(axis=1), 1)
        spread = np.sqrt(self.twin_noise_variance * self.correlation_time / rows)
        score = float(np.max(np.abs(values.sum(axis=1) / rows) / spread))
        if self.gate is not None and score > self.gate:
            return False
        if self.gate is None or score <= self.gate / 2.0:  # a growing disagreement: not learnt
            self._noise = self.forgetting * self._noise + [np.sum(values**2), finite.sum()]
        return True

    def _bounded(self, matrix: FloatArray, *, information: bool = False) -> FloatArray:
        """The covariance (or inverse ``information``; none or negative: the largest variance)
        with the eigenvalues of its relative form clipped."""
        r = self._relative
        inverse = np.linalg.inv(r)
        relative = inverse.T @ matrix @ inverse if information else r @ matrix @ r.T
        values, vectors = np.linalg.eigh((relative + relative.T) / 2.0)
        if information:
            values = np.divide(1.0, values, out=np.full_like(values, np.inf), where=values > 0)
        finite = values[np.isfinite(values)]
        largest = float(finite.max()) if finite.size else 1.0
        high = largest if self.covariance_bound is None else self.covariance_bound**2
        values = np.clip(np.where(np.isfinite(values), values, high), 1e-14 * largest, high)
        back = inverse @ vectors
        return np.asarray((back * values) @ back.T, dtype=float)


_STATE_ARRAYS = ("origin", "scale", "estimate", "gain", "error", "average", "noise", "common")
