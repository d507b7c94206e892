"""Diagnose one recording: detect, find the faulty group, isolate the faulty device."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from dpfdi.detect.tolerance import WindowTest
from dpfdi.errors import InputDataError, ModelFileError
from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.redundancy.system import THRUSTER, System
from dpfdi.rules.devices import compare_twins
from dpfdi.rules.isolate import faulty_group, is_healthy
from dpfdi.rules.matrix import consistency_matrices

__all__ = ["Diagnosis", "check_sampling", "diagnose"]

#: How long after the first inconsistency the matrix may take to settle on a pattern [s].
DEFAULT_HORIZON = 30.0


@dataclass(frozen=True)
class Diagnosis:
    """Verdict on one recording.

    ``status`` is ``"healthy"`` (no check ever failed), ``"isolated"`` (one group's
    pattern and one device of it disagreeing with its twin) or ``"ambiguous"``
    (a fault is present but no single device explains it; ``candidates`` lists
    the devices that may be at fault).
    """

    status: str
    groups: tuple[str, ...]
    matrix: list[list[int]]
    faulty_group: str | None = None
    faulty_device: str | None = None
    detected_at: float | None = None
    isolated_at: float | None = None
    candidates: tuple[str, ...] = ()
    explanation: str = ""
    evidence: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation (the keys of ``dpfdi diagnose --json``)."""
        return {
            "status": self.status,
            "groups": list(self.groups),
            "matrix": self.matrix,
            "faulty_group": self.faulty_group,
            "faulty_device": self.faulty_device,
            "detected_at": self.detected_at,
            "isolated_at": self.isolated_at,
            "candidates": list(self.candidates),
            "explanation": self.explanation,
            "evidence": self.evidence,
        }


def diagnose(
    table: pd.DataFrame,
    model: IdentifiedModel,
    *,
    system: System = THRUSTER,
    test: WindowTest | None = None,
    horizon: float = DEFAULT_HORIZON,
) -> Diagnosis:
    """Run the paper's FDI on a recording.

    The rule matrix is evaluated at every sample. At the first inconsistency
    (``detected_at``) the matrix is watched for up to ``horizon`` seconds until it
    shows a single group's pattern; the devices of that group are then compared
    with their twins over the same window, and the one that disagrees is the
    faulty device.
    """
    test = test or WindowTest()
    if model.parameter_names != system.parameter_names:
        raise ModelFileError(
            f"the model (system {model.system!r}, parameters {', '.join(model.parameter_names)}) "
            f"does not belong to the system {system.name!r}"
        )
    groups = system.groups
    twins = system.twins
    outputs = evaluate_groups(table, model, system)
    trace = consistency_matrices(outputs, model, test)
    names = trace.names
    time = trace.time
    unhealthy = np.array([not is_healthy(m) for m in trace.matrix]) & trace.ready
    if not unhealthy.any():
        last = int(np.flatnonzero(trace.ready)[-1]) if trace.ready.any() else len(time) - 1
        return Diagnosis(
            "healthy", names, trace.at(last),
            explanation="every pair of groups agreed over every window",
        )
    first = int(np.argmax(unhealthy))
    detected_at = float(time[first])
    end = int(np.searchsorted(time, detected_at + horizon, side="right"))
    for index in range(first, min(end, len(time))):
        g = faulty_group(trace.matrix[index])
        if g is None:
            continue
        group = groups[g]
        comparisons = compare_twins(table, model, group.devices, twins, test)
        disagreeing = [c.device for c in comparisons if not c.verdict.consistent[index]]
        evidence = _evidence(trace, index, comparisons)
        if len(disagreeing) == 1:
            device = disagreeing[0]
            return Diagnosis(
                "isolated", names, trace.at(index), group.name, device, detected_at,
                float(time[index]), (device,),
                explanation=(
                    f"{group.name} disagrees with every other group while the others agree, "
                    f"and {device} disagrees with its twin {twins[device]}"
                ),
                evidence=evidence,
            )
        reason = (
            "several of its devices disagree with their twins"
            if disagreeing else "none of its devices disagrees with its twin yet"
        )
        if disagreeing:
            return Diagnosis(
                "ambiguous", names, trace.at(index), group.name, None, detected_at,
                float(time[index]), tuple(disagreeing),
                explanation=f"{group.name} is inconsistent but {reason}",
                evidence=evidence,
            )
    index = min(end, len(time)) - 1
    matrix = trace.matrix[index]
    involved = sorted(
        {d for g, grp in enumerate(groups) if (matrix[g] == 0).any() for d in grp.devices}
    )
    return Diagnosis(
        "ambiguous", names, trace.at(index), None, None, detected_at, None, tuple(involved),
        explanation="the rule matrix matches no single faulty group",
        evidence=_evidence(trace, index, []),
    )


def _evidence(trace: Any, index: int, comparisons: Sequence[Any]) -> dict[str, Any]:
    return {
        "time": float(trace.time[index]),
        "mean_statistic": np.round(trace.mean_statistic[index], 3).tolist(),
        "variance_statistic": np.round(trace.variance_statistic[index], 3).tolist(),
        "twins": {
            c.device: {
                "twin": c.twin,
                "consistent": bool(c.verdict.consistent[index]),
                "mean_statistic": round(float(c.verdict.mean_statistic[index]), 3),
                "variance_statistic": round(float(c.verdict.variance_statistic[index]), 3),
            }
            for c in comparisons
        },
    }


def check_sampling(table: pd.DataFrame, model: IdentifiedModel, source: str) -> None:
    """Check that the recording is sampled uniformly at the model's sample rate.

    Raises :class:`~dpfdi.errors.InputDataError` naming the first offending row.
    """
    time = table["time"].to_numpy(float)
    if len(time) < 2:
        raise InputDataError(source, f"only {len(time)} sample; a diagnosis needs a time series")
    period = 1.0 / model.sample_rate
    steps = np.diff(time)
    off = np.abs(steps - period) > 0.1 * period
    if off.any():
        index = int(np.argmax(off)) + 1
        raise InputDataError(
            source,
            f"time step {steps[index - 1]:g} s; expected uniform sampling every {period:g} s "
            f"({model.sample_rate:g} Hz, the model's rate)",
            row=index + 2,
            column="time",
        )
