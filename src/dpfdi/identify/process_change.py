"""Process parameter changes: the plant changed, not a sensor (the paper's third fault class).

A sensor fault makes the groups disagree, and the rule matrix points at one of
them. A change of the plant — propeller fouling raising K_Q by 10 % over an
hour — keeps every pair of twin groups consistent and moves the model
parameters instead. :class:`ProcessChangeDetector` keeps the model identified on
line (:class:`~dpfdi.identify.online.OnlineIdentifier`) while the caller
reports no sensor fault, and compares each function's parameters with the
reference by the Wald statistic

    W = (theta - theta₀)ᵀ·(P + V₀)⁻¹·(theta - theta₀)

(``P`` the on-line covariance, ``V₀`` the reference's, eq. (10)), chi-square with
as many degrees of freedom as the function has parameters when nothing
changed. A change is reported when ``W`` stays above its threshold for the
persistence time; while a sensor fault is suspected the identifier is frozen,
so that a drifting sensor is neither learnt nor reported as a plant change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from dpfdi.errors import ConfigError
from dpfdi.identify.model import IdentifiedModel
from dpfdi.identify.online import OnlineIdentifier
from dpfdi.redundancy.system import System

__all__ = [
    "ParameterChange",
    "ProcessChange",
    "ProcessChangeDetector",
    "wald_statistic",
]

FloatArray = NDArray[np.float64]

#: Reason given to the identifier while the caller suspects a sensor fault.
SENSOR_FAULT = "sensor fault suspected"

#: Upper-tail probability of the level a standing change's statistic must fall below to end.
CLEAR_LEVEL = 0.05


def wald_statistic(difference: ArrayLike, covariance: ArrayLike) -> float:
    """``dᵀ·C⁻¹·d``: chi-square with ``len(d)`` degrees of freedom when ``d ~ N(0, C)``.

    >>> wald_statistic([2.0, 0.0], [[4.0, 0.0], [0.0, 1.0]])
    1.0
    """
    d = np.asarray(difference, dtype=float)
    c = np.asarray(covariance, dtype=float)
    return float(d @ np.linalg.pinv((c + c.T) / 2.0, hermitian=True) @ d)


@dataclass(frozen=True)
class ParameterChange:
    """How far one parameter moved from the reference.

    ``relative_change`` and ``interval`` (at the detector's level) are fractions of
    the reference value; ``z`` is the change over its standard deviation;
    ``significant`` when ``|z|`` exceeds the detector's per-parameter critical value.
    """

    name: str
    reference: float
    estimate: float
    relative_change: float
    interval: tuple[float, float]
    z: float
    significant: bool

    def describe(self) -> str:
        """One line for a report.

        >>> change = ParameterChange("reactive.load_ahead", 1.0, 1.1, 0.1, (0.08, 0.12), 9.0, True)
        >>> change.describe()
        'reactive.load_ahead +10.0 % (interval +8.0 … +12.0 %)'
        """
        low, high = self.interval
        return (
            f"{self.name} {100 * self.relative_change:+.1f} % "
            f"(interval {100 * low:+.1f} … {100 * high:+.1f} %)"
        )


@dataclass(frozen=True)
class ProcessChange:
    """A confirmed change of one function's parameters while every group agreed.

    ``since``: when the statistic first exceeded the threshold (in this episode);
    ``time``: the latest sample used; ``parameters``: every parameter of the function.
    """

    time: float
    since: float
    function: str
    statistic: float
    threshold: float
    level: float
    parameters: tuple[ParameterChange, ...]

    @property
    def changed(self) -> tuple[ParameterChange, ...]:
        """The parameters whose change is significant on its own."""
        return tuple(p for p in self.parameters if p.significant)

    def describe(self) -> str:
        """A short report for an operator."""
        moved = self.changed or self.parameters
        lines = [
            f"process change in {self.function!r} since t = {self.since:.0f} s "
            f"(W = {self.statistic:.1f} > {self.threshold:.1f}):"
        ]
        return "\n".join(lines + [f"  {p.describe()}" for p in moved])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return {
            "time": self.time,
            "since": self.since,
            "function": self.function,
            "statistic": self.statistic,
            "threshold": self.threshold,
            "level": self.level,
            "parameters": [
                {**vars(p), "interval": list(p.interval)} for p in self.parameters
            ],
        }


class ProcessChangeDetector:
    """Detect a change of the plant's parameters that all redundant groups agree on.

    Each :meth:`update` takes the next table chunk and the caller's verdict
    ``sensor_fault_suspected`` (from the rule matrix and the twin comparisons,
    e.g. :func:`~dpfdi.rules.isolate.groups_disagree`). With a suspected fault the identifier is
    frozen and nothing is reported; otherwise it learns the chunk and each
    function's Wald statistic is compared with its threshold, the chi-square
    quantile at ``false_alarm`` shared equally by the functions. A change
    confirmed over ``persistence`` seconds is returned (the largest relative to
    its threshold when several are) and stays :attr:`change` until the
    statistic falls back inside the chi-square's 95 % region (:attr:`clear_levels`,
    a deadband: a change near the threshold does not come and go) or :meth:`accept`
    makes the estimate the new reference.
    ``false_alarm`` is the probability that a healthy function is above its
    threshold at a given time; the persistence time removes short excursions.
    ``frame`` and ``options`` go to the :class:`OnlineIdentifier`.

    >>> from dpfdi.identify import identify
    >>> from dpfdi.plant import StationKeeping, StepTest, simulate
    >>> from dpfdi.configuration import THRUSTER
    >>> from dpfdi.sensors import measure
    >>> model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    >>> detector = ProcessChangeDetector(model, THRUSTER)
    >>> detector.update(measure(simulate(StationKeeping(), 120.0), seed=2)) is None
    True
    >>> {name: round(value, 1) for name, value in detector.thresholds.items()}
    {'active': 12.1, 'reactive': 20.0}
    """

    def __init__(
        self,
        reference: IdentifiedModel,
        system: System,
        *,
        false_alarm: float = 1e-3,
        persistence: float = 300.0,
        level: float = 0.95,
        frame: float = 1.0,
        **options: Any,
    ) -> None:
        if not 0.0 < false_alarm < 1.0:
            raise ConfigError(f"false_alarm must be a probability in (0, 1), got {false_alarm}")
        if not 0.0 <= persistence < math.inf:
            raise ConfigError(f"persistence must be zero or positive seconds, got {persistence}")
        if not 0.0 < level < 1.0:
            raise ConfigError(f"level must be in (0, 1), got {level}")
        self.identifier = OnlineIdentifier(system, reference, frame=frame, **options)
        self.system, self.reference = system, reference
        self.false_alarm, self.persistence, self.level = false_alarm, persistence, level
        self._slices = {
            name: system.parameter_slice(name)
            for name, function in system.functions.items()
            if function.parameters
        }
        from scipy.special import chdtri, ndtri  # imported here: slow to import

        share = false_alarm / len(self._slices)
        self.thresholds = {
            name: float(chdtri(where.stop - where.start, share))
            for name, where in self._slices.items()
        }
        #: A standing change ends when its statistic is back below this level.
        self.clear_levels = {
            name: min(float(chdtri(where.stop - where.start, CLEAR_LEVEL)), self.thresholds[name])
            for name, where in self._slices.items()
        }
        #: Per-parameter critical value of ``|z|``, the budget shared by all parameters.
        self.critical_z = float(ndtri(1.0 - false_alarm / (2.0 * len(system.parameter_names))))
        self._since: dict[str, float | None] = dict.fromkeys(self._slices)
        self._change: ProcessChange | None = None
        self._standing: tuple[str, float] | None = None  # the change's function and onset
        self._statistics: tuple[tuple[Any, ...], dict[str, float]] | None = None

    @property
    def statistics(self) -> dict[str, float]:
        """Each function's current Wald statistic (computed again only once the estimate
        learnt a frame, the reference changed or the estimator froze or thawed)."""
        estimator = self.identifier.estimator
        key = (self.identifier.time, id(self.reference), estimator.frozen)
        if self._statistics is None or self._statistics[0] != key:
            theta, covariance = estimator.theta, estimator.covariance
            total = covariance + self.reference.covariance
            self._statistics = (key, {
                name: wald_statistic(
                    theta[where] - self.reference.theta[where], total[where, where]
                )
                for name, where in self._slices.items()
            })
        return dict(self._statistics[1])

    @property
    def change(self) -> ProcessChange | None:
        """The standing confirmed change, if any."""
        return self._change

    def update(
        self, chunk: pd.DataFrame | Mapping[str, Any], *, sensor_fault_suspected: bool = False
    ) -> ProcessChange | None:
        """Learn the next chunk (unless a sensor fault is suspected) and test for a change."""
        if sensor_fault_suspected:
            self.identifier.estimator.freeze(SENSOR_FAULT)
            self.identifier.update(chunk)
            self._since = dict.fromkeys(self._slices)
            self._change = None  # a standing change stays: the suspicion says nothing of the plant
            return None
        if self.identifier.estimator.frozen == SENSOR_FAULT:
            self.identifier.estimator.unfreeze()
        self.identifier.update(chunk)
        time = self.identifier.time
        if math.isnan(time):
            return None
        confirmed = []
        for name, statistic in self.statistics.items():
            threshold = self.thresholds[name]
            if self._standing is not None and name == self._standing[0] and (
                statistic >= self.clear_levels[name]
            ):
                confirmed.append((statistic / threshold, name, statistic, self._standing[1]))
                continue
            if statistic < threshold:
                self._since[name] = None
                continue
            since = self._since[name]
            if since is None:
                since = self._since[name] = time
            if time - since >= self.persistence:
                confirmed.append((statistic / threshold, name, statistic, since))
        if not confirmed:
            self._change = self._standing = None
            return None
        _, name, statistic, since = max(confirmed)
        self._change = self._describe(name, statistic, since, time)
        self._standing = (name, since)
        return self._change

    def accept(self) -> IdentifiedModel:
        """Make the on-line estimate the reference (the plant did change); return it."""
        self._statistics = None
        self.reference = self.identifier.as_model()
        self._since = dict.fromkeys(self._slices)
        self._change = self._standing = None
        return self.reference

    def get_state(self) -> dict[str, Any]:
        """The detector's memory, JSON-ready (the reference's parameters included)."""
        return {
            "identifier": self.identifier.get_state(),
            "since": self._since,
            "standing": None if self._standing is None else list(self._standing),
            "reference_theta": self.reference.theta.tolist(),
            "reference_covariance": self.reference.covariance.tolist(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state` (the standing change is described again by the next
        update)."""
        self._statistics = None
        self.identifier.set_state(state["identifier"])
        self._since = {
            name: None if state["since"][name] is None else float(state["since"][name])
            for name in self._slices
        }
        self.reference = replace(
            self.reference,
            theta=np.array(state["reference_theta"], dtype=float),
            covariance=np.array(state["reference_covariance"], dtype=float),
        )
        self._change = None
        standing = state.get("standing")
        self._standing = None if standing is None else (str(standing[0]), float(standing[1]))

    def _describe(
        self, function: str, statistic: float, since: float, time: float
    ) -> ProcessChange:
        where = self._slices[function]
        names = self.system.parameter_names[where]
        reference = self.reference.theta[where]
        estimate = self.identifier.estimator.theta[where]
        total = self.identifier.estimator.covariance + self.reference.covariance
        spread = np.sqrt(np.diag(total)[where])
        from scipy.special import ndtri

        half = float(ndtri(0.5 + self.level / 2.0))
        parameters = []
        for name, ref, value, sd in zip(names, reference, estimate, spread, strict=True):
            size = abs(float(ref)) or 1.0
            z = float((value - ref) / sd)
            parameters.append(ParameterChange(
                name=name, reference=float(ref), estimate=float(value),
                relative_change=float((value - ref) / size),
                interval=(float((value - ref - half * sd) / size),
                          float((value - ref + half * sd) / size)),
                z=z, significant=abs(z) > self.critical_z,
            ))
        return ProcessChange(
            time=time, since=since, function=function, statistic=statistic,
            threshold=self.thresholds[function], level=self.level,
            parameters=tuple(parameters),
        )
