"""The identified model: parameters, covariance, noise levels; JSON file I/O.

:func:`~dpfdi.identify.fit.identify` makes one from fault-free data.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.decorrelate import NOISE_KINDS, Whitener
from dpfdi.errors import ModelFileError
from dpfdi.filters import GaussianSmoother
from dpfdi.identify.virtual import VirtualSensor
from dpfdi.redundancy.system import System

__all__ = ["MODEL_FORMAT", "IdentifiedModel", "PairCalibration"]

FloatArray = NDArray[np.float64]

#: Identifier and version written into every model file.
MODEL_FORMAT = "dpfdi-model/1"


@dataclass(frozen=True)
class PairCalibration:
    """Spread of the residual between two groups on the fault-free identification data.

    ``scale`` multiplies the predicted standard deviation (1.0 when both functions give
    their noise sensitivities, whose whitener then predicts the spread whole; otherwise
    it absorbs what the noise misses); ``correlation_time`` is the
    integrated autocorrelation time of the normalised residual, in samples;
    ``whitener`` turns the normalised residual into white innovations.
    """

    scale: float
    correlation_time: float
    whitener: Whitener

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return {
            "scale": self.scale,
            "correlation_time": self.correlation_time,
            "block": self.whitener.block,
            "coefficients": list(self.whitener.coefficients),
            "innovation": self.whitener.innovation,
            "level_error": self.whitener.level_error,
            "long_run_error": self.whitener.long_run_error,
            "noise": self.whitener.noise,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PairCalibration:
        """Inverse of :meth:`to_dict`."""
        whitener = Whitener(
            int(data["block"]),
            tuple(float(c) for c in data["coefficients"]),
            float(data["innovation"]),
            float(data.get("level_error", 0.0)),
            float(data.get("long_run_error", 0.0)),
            _noise_kind(data.get("noise")),
        )
        return cls(float(data["scale"]), float(data["correlation_time"]), whitener)


def _noise_kind(value: Any) -> str | None:
    if value is None:
        return None
    if value in NOISE_KINDS:
        return str(value)
    raise ValueError(f"noise must be one of {', '.join(NOISE_KINDS)} or null, got {value!r}")


@lru_cache(maxsize=16)
def _smoother(width: float, sample_rate: float) -> GaussianSmoother:
    return GaussianSmoother(width=width, sample_rate=sample_rate)


@dataclass(frozen=True)
class IdentifiedModel:
    """Identified model functions of one thruster.

    Attributes
    ----------
    parameter_names : qualified ``function.parameter`` names, in the order of ``theta``.
    theta : parameter estimates.
    covariance : parameter covariance, eq. (10), with the long-run residual variance.
    residual_variance : s² of the least-squares fit [W²].
    samples : equations used in the fit.
    sample_rate : of the identification data [Hz].
    smoother_width : Gaussian kernel width [s].
    noise : standard deviation of each instrument's noise, as declared or else from the
        twin differences: the value the tests use.
    twin_noise : each twinned instrument's noise estimated from the twin differences,
        reported beside a declared value (which wins).
    calibration : per pair of groups (and of twins) ``"A|B"``, its :class:`PairCalibration`.
    system : name of the system the model belongs to.
    repeat_probability : per instrument, how often a live reading repeated the
        previous one in the identification data (upper bound when it never did).
    virtual : per physical variable, its estimate from the others (validated signals).
    """

    parameter_names: tuple[str, ...]
    theta: FloatArray
    covariance: FloatArray
    residual_variance: float
    samples: int
    sample_rate: float
    smoother_width: float
    noise: dict[str, float]
    calibration: dict[str, PairCalibration] = field(default_factory=dict)
    system: str = ""
    repeat_probability: dict[str, float] = field(default_factory=dict)
    virtual: dict[str, VirtualSensor] = field(default_factory=dict)
    twin_noise: dict[str, float] = field(default_factory=dict)

    @property
    def smoother(self) -> GaussianSmoother:
        """The filter used to build the regressors (one object per width and rate, its
        kernels computed once)."""
        return _smoother(self.smoother_width, self.sample_rate)

    @property
    def parameters(self) -> dict[str, float]:
        """Parameters by name."""
        return dict(zip(self.parameter_names, map(float, self.theta), strict=True))

    def interval(self, level: float = 0.95) -> tuple[FloatArray, FloatArray]:
        """Two-sided confidence interval of each parameter, normal approximation."""
        from scipy.special import ndtri  # imported here: slow to import

        half = ndtri(0.5 + level / 2) * np.sqrt(np.diag(self.covariance))
        return self.theta - half, self.theta + half

    def check_against(self, system: System, source: str = "the model") -> None:
        """Refuse to run with a system the model was not identified for.

        The parameters, every pair of groups and of twins must be calibrated and every
        instrument's noise known; ``source`` names the model (its file) in the error.

        Raises
        ------
        ModelFileError
            One line naming the model, the system and the first thing missing.
        """
        where = f"{source} (identified for {self.system!r})" if self.system else source
        hint = f"; identify the model with the configuration of {system.name!r}"
        if self.parameter_names != system.parameter_names:
            raise ModelFileError(
                f"{where} does not fit {system.name!r}: its parameters are "
                f"{', '.join(self.parameter_names)}, the system's "
                f"{', '.join(system.parameter_names)}{hint}")
        groups = [g.name for g in system.groups]
        pairs = [(a, b) for k, a in enumerate(groups) for b in groups[k + 1:]]
        pairs += [(a, b) for a, b in system.twins.items() if a < b]
        for first, second in pairs:
            if f"{first}|{second}" not in self.calibration and (
                    f"{second}|{first}" not in self.calibration):
                raise ModelFileError(f"{where} does not fit {system.name!r}: it has no "
                                     f"calibration of {first}|{second}{hint}")
        read = sorted({d for g in system.groups for d in g.devices} - set(self.noise))
        if read:
            raise ModelFileError(f"{where} does not fit {system.name!r}: it has no noise of "
                                 f"{', '.join(read)}{hint}")

    def pair(self, first: str, second: str) -> PairCalibration:
        """Calibration of a pair of groups (order does not matter)."""
        key = f"{first}|{second}"
        if key not in self.calibration:
            key = f"{second}|{first}"
        if key not in self.calibration:
            raise KeyError(f"the model has no calibration of the pair {first}|{second}")
        return self.calibration[key]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return {
            "format": MODEL_FORMAT,
            "system": self.system,
            "parameter_names": list(self.parameter_names),
            "parameters": self.parameters,
            "covariance": self.covariance.tolist(),
            "residual_variance": self.residual_variance,
            "samples": self.samples,
            "sample_rate": self.sample_rate,
            "smoother_width": self.smoother_width,
            "noise": self.noise,
            "calibration": {key: value.to_dict() for key, value in self.calibration.items()},
            "repeat_probability": self.repeat_probability,
            "virtual": {name: sensor.to_dict() for name, sensor in self.virtual.items()},
            "twin_noise": self.twin_noise,
        }

    def save(self, path: str | Path) -> None:
        """Write the model as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<model>") -> IdentifiedModel:
        """Rebuild a model from :meth:`to_dict` output, checking every field."""
        if not isinstance(data, dict) or data.get("format") != MODEL_FORMAT:
            raise ModelFileError(
                f"{source}: not a dpfdi model file (expected format {MODEL_FORMAT!r})"
            )
        field = "parameters"

        def read(name: str, convert: Any) -> Any:
            nonlocal field
            field = name
            return convert(data[name])

        try:
            parameters = read("parameters", lambda value: value)
            if not isinstance(parameters, dict) or not parameters:
                raise ValueError("expected a non-empty mapping of names to numbers")
            # The order of the names fixes the order of theta and of the covariance.
            names = tuple(str(name) for name in data.get("parameter_names", list(parameters)))
            theta = np.array([float(parameters[name]) for name in names])
            covariance = read("covariance", lambda value: np.array(value, dtype=float))
            if covariance.shape != (len(theta), len(theta)):
                raise ValueError(f"expected a {len(theta)}×{len(theta)} matrix")
            calibration = read("calibration", lambda value: {
                str(key): PairCalibration.from_dict(entry) for key, entry in value.items()
            })
            field = "repeat_probability"
            repeats = {str(k): float(v) for k, v in data.get("repeat_probability", {}).items()}
            field = "twin_noise"
            twin_noise = {str(k): float(v) for k, v in data.get("twin_noise", {}).items()}
            field = "virtual"
            virtual = {
                str(k): VirtualSensor.from_dict(str(k), v)
                for k, v in data.get("virtual", {}).items()
            }
            model = cls(
                parameter_names=names,
                theta=theta,
                covariance=covariance,
                residual_variance=read("residual_variance", float),
                samples=read("samples", int),
                sample_rate=read("sample_rate", float),
                smoother_width=read("smoother_width", float),
                noise=read("noise", lambda value: {str(k): float(v) for k, v in value.items()}),
                calibration=calibration,
                system=str(data.get("system", "")),
                repeat_probability=repeats,
                virtual=virtual,
                twin_noise=twin_noise,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            if isinstance(error, KeyError) and error.args and error.args[0] == field:
                detail = f"missing field {field!r}"
            elif isinstance(error, KeyError):
                detail = f"field {field!r}: missing entry {error}"
            else:
                detail = f"field {field!r}: {error}"
            raise ModelFileError(f"{source}: invalid model file: {detail}") from None
        if not np.all(np.isfinite(theta)) or model.sample_rate <= 0:
            raise ModelFileError(f"{source}: invalid model file: non-finite parameters")
        return model

    @classmethod
    def load(cls, path: str | Path) -> IdentifiedModel:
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
