"""The identified thruster model: parameters, covariance, noise levels; JSON file I/O.

:func:`identify` fits both model functions at once by least squares on a
fault-free step test (eqs. (8)–(10)), estimates each instrument's noise from the
difference with its twin, and calibrates each pair of groups' residual spread.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.special import ndtri

from dpfdi.errors import InputDataError, ModelFileError
from dpfdi.identify.derivatives import GaussianSmoother
from dpfdi.identify.least_squares import fit_least_squares
from dpfdi.redundancy.functions import PARAMETER_NAMES, active_terms, reactive_regressors

__all__ = ["MODEL_FORMAT", "PairCalibration", "ThrusterModel", "identify"]

FloatArray = NDArray[np.float64]

#: Identifier and version written into every model file.
MODEL_FORMAT = "dpfdi-thruster-model/1"


@dataclass(frozen=True)
class PairCalibration:
    """Spread of the residual between two groups on the fault-free identification data.

    ``scale`` multiplies the predicted standard deviation (it absorbs model error,
    1.0 when the residual is pure instrument noise); ``correlation_time`` is the
    integrated autocorrelation time of the normalised residual, in samples.
    """

    scale: float
    correlation_time: float


@dataclass(frozen=True)
class ThrusterModel:
    """Identified model functions of one thruster.

    Attributes
    ----------
    theta : parameters, named by :data:`~dpfdi.redundancy.functions.PARAMETER_NAMES`.
    covariance : parameter covariance, eq. (10), with the long-run residual variance.
    residual_variance : s² of the least-squares fit [W²].
    samples : equations used in the fit.
    sample_rate : of the identification data [Hz].
    smoother_width : Gaussian kernel width [s].
    noise : standard deviation of each instrument's noise, from the twin differences.
    calibration : per pair of groups ``"A|B"``, its :class:`PairCalibration`.
    """

    theta: FloatArray
    covariance: FloatArray
    residual_variance: float
    samples: int
    sample_rate: float
    smoother_width: float
    noise: dict[str, float]
    calibration: dict[str, PairCalibration] = field(default_factory=dict)

    @property
    def smoother(self) -> GaussianSmoother:
        """The filter used to build the regressors."""
        return GaussianSmoother(width=self.smoother_width, sample_rate=self.sample_rate)

    @property
    def parameters(self) -> dict[str, float]:
        """Parameters by name."""
        return dict(zip(PARAMETER_NAMES, map(float, self.theta), strict=True))

    def interval(self, level: float = 0.95) -> tuple[FloatArray, FloatArray]:
        """Two-sided confidence interval of each parameter, normal approximation."""
        half = ndtri(0.5 + level / 2) * np.sqrt(np.diag(self.covariance))
        return self.theta - half, self.theta + half

    def pair(self, first: str, second: str) -> PairCalibration:
        """Calibration of a pair of groups (order does not matter)."""
        key = f"{first}|{second}"
        if key not in self.calibration:
            key = f"{second}|{first}"
        return self.calibration.get(key, PairCalibration(1.0, 1.0))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return {
            "format": MODEL_FORMAT,
            "parameters": self.parameters,
            "covariance": self.covariance.tolist(),
            "residual_variance": self.residual_variance,
            "samples": self.samples,
            "sample_rate": self.sample_rate,
            "smoother_width": self.smoother_width,
            "noise": self.noise,
            "calibration": {key: asdict(value) for key, value in self.calibration.items()},
        }

    def save(self, path: str | Path) -> None:
        """Write the model as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<model>") -> ThrusterModel:
        """Rebuild a model from :meth:`to_dict` output, checking every field."""
        if not isinstance(data, dict) or data.get("format") != MODEL_FORMAT:
            raise ModelFileError(
                f"{source}: not a dpfdi model file (expected format {MODEL_FORMAT!r})"
            )
        try:
            parameters = data["parameters"]
            theta = np.array([float(parameters[name]) for name in PARAMETER_NAMES])
            covariance = np.array(data["covariance"], dtype=float)
            if covariance.shape != (len(theta), len(theta)):
                raise ValueError(f"covariance must be {len(theta)}×{len(theta)}")
            calibration = {
                str(key): PairCalibration(float(v["scale"]), float(v["correlation_time"]))
                for key, v in data.get("calibration", {}).items()
            }
            model = cls(
                theta=theta,
                covariance=covariance,
                residual_variance=float(data["residual_variance"]),
                samples=int(data["samples"]),
                sample_rate=float(data["sample_rate"]),
                smoother_width=float(data["smoother_width"]),
                noise={str(k): float(v) for k, v in data["noise"].items()},
                calibration=calibration,
            )
        except (KeyError, TypeError, ValueError) as error:
            detail = f"missing field {error}" if isinstance(error, KeyError) else str(error)
            raise ModelFileError(f"{source}: invalid model file: {detail}") from None
        if not np.all(np.isfinite(theta)) or model.sample_rate <= 0:
            raise ModelFileError(f"{source}: invalid model file: non-finite parameters")
        return model

    @classmethod
    def load(cls, path: str | Path) -> ThrusterModel:
        """Read a model written by :meth:`save`."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as error:
            raise ModelFileError(f"{path}: cannot read model file: {error.strerror}") from None
        except UnicodeDecodeError:
            raise ModelFileError(f"{path}: not a dpfdi model file (not UTF-8 text)") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise ModelFileError(
                f"{path}: not a dpfdi model file (invalid JSON at line {error.lineno}: {error.msg})"
            ) from None
        return cls.from_dict(data, source=str(path))


def identify(
    table: pd.DataFrame, *, smoother_width: float = 0.3, source: str = "<data>"
) -> ThrusterModel:
    """Identify the model functions from a fault-free step test.

    Both functions are fitted at once from the power balance
    ``g*(V_a·I_a) = R_a·g*(I_a²) + MVr(n)``, with the regressors built from the
    primary instruments and the same regressors built from their twins as
    instrumental variables (noise in a regressor biases plain least squares; the
    twins' noise is independent of it). The residual of filtered data is
    correlated in time and its spread depends on the operating point, so the
    covariance (10) is computed in its Newey–West form.

    >>> from dpfdi.plant import StepTest, simulate
    >>> from dpfdi.sensors import measure
    >>> model = identify(measure(simulate(StepTest(), 600.0), seed=3))
    >>> shaft_inertia = model.parameters["inertia_term"] / (4 * np.pi**2)
    >>> bool(abs(shaft_inertia - 25_000.0) < 500.0)
    True
    """
    time = table["time"].to_numpy(float)
    if len(time) < 100:
        raise InputDataError(source, f"identification needs at least 100 samples, got {len(time)}")
    sample_rate = float(1.0 / np.median(np.diff(time)))
    smoother = GaussianSmoother(width=smoother_width, sample_rate=sample_rate)

    def column(name: str) -> FloatArray:
        return table[name].to_numpy(float)

    power, copper = active_terms(column("ia"), column("va"), smoother)
    regressors = np.column_stack([copper, reactive_regressors(column("n"), smoother)])
    twin_copper = active_terms(column("ia_r"), column("va_r"), smoother)[1]
    twins = np.column_stack([twin_copper, reactive_regressors(column("n_r"), smoother)])
    inside = slice(smoother.margin, len(time) - smoother.margin)
    try:
        fit = fit_least_squares(
            regressors[inside], power[inside], twins[inside], correlation_lags=4 * smoother.margin
        )
    except (ValueError, np.linalg.LinAlgError) as error:
        raise InputDataError(source, f"cannot identify: {error}") from None
    # Two instruments of one variable cannot tell whose noise is whose: each is
    # given half the variance of their difference.
    noise = {}
    for name in ("ia", "va", "n"):
        spread = float(np.std(column(name) - column(name + "_r")) / np.sqrt(2.0))
        noise[name] = noise[name + "_r"] = spread
    model = ThrusterModel(
        theta=fit.theta,
        covariance=fit.covariance,
        residual_variance=fit.residual_variance,
        samples=fit.samples,
        sample_rate=sample_rate,
        smoother_width=smoother_width,
        noise=noise,
    )
    return _calibrated(model, table)


def integrated_correlation_time(series: FloatArray, max_lag: int | None = None) -> float:
    """Integrated autocorrelation time ``1 + 2·sum(rho_k)`` in samples, Sokal's window.

    >>> rng = np.random.default_rng(0)
    >>> round(integrated_correlation_time(rng.standard_normal(20000)), 1)
    1.0
    """
    x = np.asarray(series, dtype=float) - np.mean(series)
    count = len(x)
    size = 1 << (2 * count - 1).bit_length()
    spectrum = np.fft.rfft(x, size)
    autocovariance = np.fft.irfft(spectrum * np.conj(spectrum), size)[:count]
    rho = autocovariance / autocovariance[0]
    limit = max_lag or count // 4
    tau = 1.0
    for lag in range(1, limit):
        tau += 2.0 * rho[lag]
        if lag >= 5.0 * tau:
            break
    return max(tau, 1.0)


def _calibrated(model: ThrusterModel, table: pd.DataFrame) -> ThrusterModel:
    from dpfdi.redundancy.groups import DEFAULT_GROUPS, evaluate_groups
    from dpfdi.rules.residuals import pair_residuals

    outputs = evaluate_groups(table, model)
    calibration: dict[str, PairCalibration] = {}
    for i, j in combinations(range(len(DEFAULT_GROUPS)), 2):
        residual, variance, _ = pair_residuals(outputs, model, i, j)
        normalised = residual[outputs.valid] / np.sqrt(variance[outputs.valid])
        scale = float(np.sqrt(np.mean(normalised**2)))
        tau = integrated_correlation_time(normalised / scale)
        key = f"{outputs.names[i]}|{outputs.names[j]}"
        calibration[key] = PairCalibration(max(scale, 1.0), tau)
    for device, twin in (("ia", "ia_r"), ("va", "va_r"), ("n", "n_r")):
        spread = np.hypot(model.noise[device], model.noise[twin])
        difference = (table[device].to_numpy(float) - table[twin].to_numpy(float)) / spread
        tau = integrated_correlation_time(difference)
        calibration[f"{device}|{twin}"] = PairCalibration(1.0, tau)
    return ThrusterModel(**{**model.__dict__, "calibration": calibration})
