"""Diagnose one recording: detect, find the faulty group, isolate and identify the fault."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np
import pandas as pd

from dpfdi.detect.settings import DetectionSettings
from dpfdi.enums import Status, member
from dpfdi.errors import InputDataError
from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.redundancy.system import System
from dpfdi.rules.attribution import Attribution, AttributionSettings, attribute, block_means
from dpfdi.rules.decision import decide
from dpfdi.rules.devices import compare_twins, freeze_alarms
from dpfdi.rules.fault_identification import FaultEstimate, identify_fault
from dpfdi.rules.residuals import normalised_pair
from dpfdi.rules.sequential import RESIDUAL_TESTS, ResidualVerdict, test_residual
from dpfdi.rules.twin_sets import (
    attributed_matrix,
    attribution_block,
    references,
    sets_with_disagreeing_twins,
    twin_sets,
)

__all__ = ["Diagnosis", "check_sampling", "diagnose"]


@dataclass(frozen=True)
class Diagnosis:
    """Verdict on one recording.

    ``status`` is ``"healthy"`` (no test alarmed), ``"isolated"`` (one group's
    pattern and one device of it disagreeing with its twin, or frozen) or
    ``"ambiguous"`` (a fault is present but no single device explains it;
    ``candidates`` lists the devices that may be at fault).
    """

    status: str
    groups: tuple[str, ...]
    matrix: list[list[int]]
    faulty_group: str | None = None
    faulty_device: str | None = None
    detected_at: float | None = None
    isolated_at: float | None = None
    candidates: tuple[str, ...] = ()
    fault: FaultEstimate | None = None
    explanation: str = ""
    statistics: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.status, Status):
            object.__setattr__(self, "status", member(Status, self.status, "Diagnosis.status"))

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
            "fault_type": self.fault.kind if self.fault else None,
            "fault_since": self.fault.since if self.fault else None,
            "fault_parameters": self.fault.to_dict() if self.fault else {},
            "explanation": self.explanation,
            "statistics": self.statistics,
        }


@dataclass(frozen=True)
class _Evidence:
    """Every test's outcome on one recording, at raw-sample resolution."""

    time: np.ndarray
    pairs: dict[tuple[int, int], ResidualVerdict]
    twins: dict[str, ResidualVerdict]
    frozen: dict[str, int]
    values: np.ndarray | None = None
    valid: np.ndarray | None = None

    def matrix(self, groups: int, index: int) -> np.ndarray:
        m = np.ones((groups, groups), dtype=np.int8)
        for (i, j), verdict in self.pairs.items():
            if not verdict.consistent_at(index):
                m[i, j] = m[j, i] = 0
        return m

    def disagreeing(self, index: int) -> set[str]:
        """Devices of twin pairs that disagree (both members), and frozen devices."""
        moved = {d for d, v in self.twins.items() if not v.consistent_at(index)}
        return moved | self.frozen_by(index)

    def frozen_by(self, index: int) -> set[str]:
        return {d for d, at in self.frozen.items() if at <= index}

    def events(self) -> list[int]:
        indices = {v.alarm_index for v in self.pairs.values() if v.alarm_index is not None}
        indices |= {v.alarm_index for v in self.twins.values() if v.alarm_index is not None}
        indices |= set(self.frozen.values())
        return sorted(int(i) for i in indices)


def diagnose(
    table: pd.DataFrame,
    model: IdentifiedModel,
    system: System,
    *,
    settings: DetectionSettings | None = None,
) -> Diagnosis:
    """Run the FDI on a recording.

    Every pair of groups is checked by sequential tests (mean, variance, drift)
    on its whitened residual; each device is compared with its twin by the same
    tests and watched by a freeze test. At the first alarm (``detected_at``) the
    latched rule matrix is followed for up to ``settings.horizon`` seconds until
    it shows a single group's pattern and exactly one device of that group
    disagrees with its twin (or froze): that device is isolated and its fault
    identified. Anything else is "ambiguous", with the candidates.
    """
    settings = settings or DetectionSettings()
    model.check_against(system)
    sets = twin_sets(system) if settings.unmeasured_load else None
    evidence = _gather(table, model, system, settings, sets)
    if sets is not None:
        return _diagnose_under_load(table, model, system, settings, evidence, sets)
    names = tuple(g.name for g in system.groups)
    time = evidence.time
    events = evidence.events()
    if not events:
        return Diagnosis(
            "healthy", names, evidence.matrix(len(names), len(time) - 1).tolist(),
            explanation="no test alarmed: every pair of groups and every pair of twins agreed",
            statistics=_statistics(evidence, names, len(time) - 1),
        )
    first = events[0]
    detected_at = float(time[first])
    horizon = int(np.searchsorted(time, detected_at + settings.horizon, side="right")) - 1
    for index in [e for e in events if e <= horizon]:
        matrix = evidence.matrix(len(names), index)
        pairs = [frozenset((d, system.twins[d])) for d, v in evidence.twins.items()
                 if not v.consistent_at(index)]
        pair_alarms = [v.alarm_index for v in evidence.pairs.values()
                       if v.alarm_index is not None and v.alarm_index <= index]
        device_since = {d: float(time[v.alarm_index]) for d, v in evidence.twins.items()
                        if v.alarm_index is not None and v.alarm_index <= index}
        for d, at in evidence.frozen.items():
            if at <= index:
                device_since[d] = min(device_since.get(d, np.inf), float(time[at]))
        decision = decide(
            system, matrix, set(pairs), evidence.frozen_by(index),
            matrix_since=float(time[min(pair_alarms)]) if pair_alarms else None,
            device_since=device_since,
        )
        if decision.status == "isolated" and decision.device is not None:
            g = decision.group if decision.group is not None else 0
            return _isolated(
                table, model, system, evidence, index, g, decision.device, detected_at,
                decision.reason,
            )
        if decision.status == "ambiguous":
            group = system.groups[decision.group] if decision.group is not None else None
            return Diagnosis(
                "ambiguous", names, matrix.tolist(), group.name if group else None, None,
                detected_at, float(time[index]), decision.candidates,
                explanation=decision.reason, statistics=_statistics(evidence, names, index),
            )
    index = min(horizon, len(time) - 1)
    matrix = evidence.matrix(len(names), index)
    involved = {d for k, grp in enumerate(system.groups) if (matrix[k] == 0).any()
                for d in grp.devices}
    involved |= evidence.disagreeing(index)
    return Diagnosis(
        "ambiguous", names, matrix.tolist(), None, None, detected_at, None,
        tuple(sorted(involved)),
        explanation="no single device explains the evidence: the rule matrix matches no single "
        "faulty group, or the devices that disagree with their twins are not in it",
        statistics=_statistics(evidence, names, index),
    )


def _diagnose_under_load(
    table: pd.DataFrame, model: IdentifiedModel, system: System, settings: DetectionSettings,
    evidence: _Evidence, sets: list[tuple[int, int]],
) -> Diagnosis:
    """The diagnosis when the load between the functions moves unmeasured.

    Detection is by the twins alone (twin groups, twin devices, freeze tests);
    at each block from the first alarm to the horizon the twin sets that parted
    are attributed (:func:`~dpfdi.rules.attribution.attribute`) and the rule matrix
    built from them goes through the same :func:`~dpfdi.rules.decision.decide`.
    """
    names = tuple(g.name for g in system.groups)
    time = evidence.time
    events = evidence.events()
    if not events:
        return Diagnosis(
            "healthy", names, np.ones((len(names), len(names)), dtype=int).tolist(),
            explanation="no test alarmed: every pair of twin groups and every pair of twins "
            "agreed (pairs of different functions carry the unmeasured load)",
            statistics=_statistics(evidence, names, len(time) - 1),
        )
    block = attribution_block(model.sample_rate)
    delay = model.smoother.margin
    first = events[0]
    detected_at = float(time[first])
    horizon = int(np.searchsorted(time, detected_at + settings.horizon, side="right")) - 1
    horizon = min(horizon, len(time) - 1)
    tracks = _Attributions(system, evidence, sets, block, delay, horizon)
    # A block's group values are known once the filter's half-length after it has arrived.
    ends = range(first + (delay - first - 1) % block, horizon + 1, block)
    checkpoints = sorted({e for e in events if e <= horizon} | set(ends))
    verdicts: dict[int, Attribution] = {}
    for index in checkpoints:
        pairs = {frozenset((d, system.twins[d])) for d, v in evidence.twins.items()
                 if not v.consistent_at(index)}
        frozen = evidence.frozen_by(index)
        parted, verdicts = tracks.at(index)
        matrix = attributed_matrix(len(names), sets, parted, verdicts)
        if len(sets_with_disagreeing_twins(system, sets, pairs)) > 1:
            moved = tuple(sorted(evidence.disagreeing(index)))
            return Diagnosis(
                "ambiguous", names, matrix.tolist(), None, None, detected_at,
                float(time[index]), moved,
                explanation="devices of both functions disagree with their twins "
                f"({', '.join(moved)}): more than one sensor is at fault",
                statistics=_statistics(evidence, names, index, verdicts, sets),
            )
        decision = decide(system, matrix, pairs, frozen)
        if decision.status == "isolated" and decision.device is not None:
            g = decision.group if decision.group is not None else 0
            reason = decision.reason
            verdict = next((verdicts[s] for s in parted if verdicts.get(s) and g in
                            next(p for p in sets if p[0] == s)), None)
            if verdict is not None and verdict.decided:
                first_group, second_group = next(p for p in sets if g in p)
                reason += "; " + verdict.describe(names[first_group], names[second_group])
            return _isolated(
                table, model, system, evidence, index, g, decision.device, detected_at,
                reason, matrix,
            )
        if decision.status == "ambiguous":
            return Diagnosis(
                "ambiguous", names, matrix.tolist(), None, None, detected_at,
                float(time[index]), decision.candidates, explanation=decision.reason,
                statistics=_statistics(evidence, names, index, verdicts, sets),
            )
    parted, verdicts = tracks.at(horizon)
    matrix = attributed_matrix(len(names), sets, parted, verdicts)
    reasons = [verdicts[s].describe(names[s], names[t]) for s, t in sets if s in verdicts]
    return Diagnosis(
        "ambiguous", names, matrix.tolist(), None, None, detected_at, None,
        tuple(sorted(evidence.disagreeing(horizon))),
        explanation="no single device explains the evidence within the horizon"
        + (": " + "; ".join(reasons) if reasons else ""),
        statistics=_statistics(evidence, names, horizon, verdicts, sets),
    )


class _Attributions:
    """Each twin set's attribution at any raw index up to ``until`` (from the blocks known
    then: an attribution reads no later one), from its first twin alarm on."""

    def __init__(
        self, system: System, evidence: _Evidence, sets: list[tuple[int, int]], block: int,
        delay: int, until: int,
    ) -> None:
        assert evidence.values is not None and evidence.valid is not None
        self.sets = sets
        self.block = block
        self.delay = delay
        self.since: dict[int, tuple[int, int]] = {}
        self.paths: dict[int, Sequence[Attribution]] = {}
        other = references(system, sets)
        for first, second in sets:
            alarms = []
            pair = evidence.pairs.get((first, second))
            if pair is not None and pair.alarm_index is not None:
                alarms.append((pair.alarm_index, pair.change_index or pair.alarm_index))
            devices = set(system.groups[first].devices) | set(system.groups[second].devices)
            for device in devices:
                verdict = evidence.twins.get(device)
                if verdict is not None and verdict.alarm_index is not None:
                    alarms.append((verdict.alarm_index,
                                   verdict.change_index or verdict.alarm_index))
                if device in evidence.frozen:
                    alarms.append((evidence.frozen[device], evidence.frozen[device]))
            if not alarms:
                continue
            alarm, change = min(alarms)
            self.since[first] = (alarm, change)
            a, b = other[first]
            reference = (evidence.values[a] + evidence.values[b]) / 2.0
            known = max((until + 1 - delay) // block, 0)  # the blocks known at until
            u = block_means(evidence.values[first] - reference, evidence.valid, block)[:known]
            v = block_means(evidence.values[second] - reference, evidence.valid, block)[:known]
            self.paths[first] = attribute(u, v, change // block, AttributionSettings())

    def at(self, index: int) -> tuple[set[int], dict[int, Attribution]]:
        parted = {s for s, (alarm, _) in self.since.items() if alarm <= index}
        verdicts = {}
        for s in parted:
            onset = self.since[s][1] // self.block
            known = (index + 1 - self.delay) // self.block - 1   # the last block known
            k = known - onset
            path = self.paths[s]
            if 0 <= k < len(path):
                verdicts[s] = path[k]
        return parted, verdicts


def _gather(
    table: pd.DataFrame, model: IdentifiedModel, system: System, settings: DetectionSettings,
    sets: list[tuple[int, int]] | None = None,
) -> _Evidence:
    outputs = evaluate_groups(table, model, system)
    pairs = list(combinations(range(len(system.groups)), 2))
    if sets is not None:
        pairs = [pair for pair in pairs if pair in sets]
    devices = system.instruments
    tests = len(pairs) * len(RESIDUAL_TESTS) + len(devices)
    run_length = settings.test_run_length(tests, model.sample_rate)
    verdicts = {}
    for i, j in pairs:
        calibration = model.pair(outputs.names[i], outputs.names[j])
        normalised, weights = normalised_pair(outputs, model, i, j, calibration.scale)
        verdicts[(i, j)] = test_residual(
            normalised, outputs.valid, calibration.whitener, run_length, weights
        )
    twins = compare_twins(table, model, devices, system.twins, run_length)
    frozen = freeze_alarms(table, model, devices, run_length)
    return _Evidence(outputs.time, verdicts, twins, frozen, outputs.values, outputs.valid)


def _isolated(
    table: pd.DataFrame, model: IdentifiedModel, system: System, evidence: _Evidence,
    index: int, g: int, device: str, detected_at: float, reason: str,
    matrix: np.ndarray | None = None,
) -> Diagnosis:
    names = tuple(grp.name for grp in system.groups)
    group = system.groups[g]
    twin = system.twins.get(device)
    fault = None
    if twin is not None:
        verdict = evidence.twins.get(device)
        start = verdict.change_index if verdict and verdict.change_index is not None else index
        fault = identify_fault(
            evidence.time, table[device].to_numpy(float), table[twin].to_numpy(float),
            model.noise[device], model.noise[twin], start,
            frozen_index=evidence.frozen.get(device),
            detected_index=verdict.alarm_index if verdict else index,
        )
    shown = evidence.matrix(len(names), index) if matrix is None else matrix
    return Diagnosis(
        "isolated", names, shown.tolist(), group.name, device,
        detected_at, float(evidence.time[index]), (device,), fault,
        explanation=reason,
        statistics=_statistics(evidence, names, index),
    )


def _statistics(
    evidence: _Evidence, names: tuple[str, ...], index: int,
    verdicts: dict[int, Attribution] | None = None, sets: list[tuple[int, int]] | None = None,
) -> dict[str, Any]:
    """The test statistics behind each matrix entry and each twin comparison at ``index``."""

    def describe(verdict: ResidualVerdict) -> dict[str, Any]:
        alarm = verdict.alarm_index
        return {
            "alarm_at": None if alarm is None else float(evidence.time[alarm]),
            "test": verdict.test,
            **{f"{name}_ratio": round(float(verdict.ratios[name][index]), 3)
               for name in RESIDUAL_TESTS},
        }

    return {
        "pairs": {f"{names[i]}|{names[j]}": describe(v) for (i, j), v in evidence.pairs.items()},
        "twins": {device: describe(v) for device, v in evidence.twins.items()},
        "frozen": {d: float(evidence.time[i]) for d, i in evidence.frozen.items()},
        **({"attribution": {
            f"{names[s]}|{names[t]}": {
                "verdict": verdicts[s].verdict,
                "split": None if np.isnan(verdicts[s].gamma) else round(verdicts[s].gamma, 3),
                "separation": round(verdicts[s].separation, 2),
            }
            for s, t in sets if s in verdicts
        }} if verdicts and sets else {}),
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
