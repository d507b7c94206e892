"""On-line identification inside the supervisor: adapt, track, report process changes.

A model identified on a step test at the quay (no inflow) does not describe a
thruster in station keeping: the current through the propeller lowers its load
at a given speed by several per cent, far more than the tests tolerate. The
:class:`Tracker` therefore first *adapts* the model to the operating condition
(``adaptation_time`` of recursive least squares started from the model with the
vague prior the system's ``variation`` gives each parameter),
then keeps *tracking* it, and the tests always use the tracked parameters. The
model at the end of the adaptation is the reference of the
:class:`~dpfdi.identify.process_change.ProcessChangeDetector`: a change all
redundant groups agree on (fouling) is reported as a process parameter change.

While the caller suspects a sensor fault the estimator is frozen, so that a
drifting sensor is neither learnt into the model nor reported as a plant change.
Samples are learnt in chunks of ``period`` seconds; a chunk is frozen if a fault
was suspected at any of its samples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dpfdi.identify.model import IdentifiedModel
from dpfdi.identify.process_change import ProcessChange, ProcessChangeDetector
from dpfdi.identify.recursive import forgetting_for_memory
from dpfdi.redundancy.system import System
from dpfdi.supervisor.options import LOAD_BLOCK, TrackingOptions

__all__ = ["Tracker", "TrackingUpdate"]

@dataclass(frozen=True)
class TrackingUpdate:
    """What one learnt chunk changed.

    ``model``: the tracked model (also while adapting); ``adapted``: the adaptation
    ended with this chunk; ``change``: the standing process change (``None`` if none);
    ``started``/``ended``: a change was newly confirmed / has stayed below its threshold
for the persistence time (a standing change is not reported twice).
    """

    model: IdentifiedModel
    adapted: bool
    change: ProcessChange | None
    started: bool
    ended: bool


class Tracker:
    """The supervisor's on-line identification of one system."""

    def __init__(
        self, system: System, model: IdentifiedModel, options: TrackingOptions, *,
        adapted: bool = False, unmeasured_load: bool = False,
    ) -> None:
        self.system, self.options = system, options
        default = (options.adaptation_prior, options.drift)
        variation = np.array([system.variation.get(name, default)
                              for name in system.parameter_names], dtype=float).reshape(-1, 2)
        start = model
        if not adapted:
            vague = np.diag((variation[:, 0] * model.theta) ** 2)
            start = replace(model, covariance=model.covariance + vague)
        block = options.block if options.block is not None else (
            LOAD_BLOCK if unmeasured_load else 0.0)
        frame = block or 1.0
        self.detector = ProcessChangeDetector(
            start, system, false_alarm=options.false_alarm, persistence=options.persistence,
            frame=frame, means=block > 0.0, forgetting=forgetting_for_memory(options.memory, frame),
            drift=variation[:, 1],
        )
        self.columns = self.detector.identifier.columns
        self._instruments = tuple(self.columns[1:])
        #: The readings a row keeps: every instrument of the system, in its order (the
        #: supervisor's own row of the sample); the identification's columns among them.
        self.source = tuple(system.instruments)
        self._pick = [self.source.index(c) for c in self._instruments]
        self.chunk_samples = max(int(round(options.period * model.sample_rate)), 1)
        self.adapting = not adapted
        self.started: float | None = None
        self._rows: list[tuple[float, tuple[float, ...]]] = []
        self._suspected = False
        self._standing = False
        self._quiet_since: float | None = None
        self._model: tuple[float, IdentifiedModel] | None = None

    @property
    def suspected(self) -> bool:
        """Whether a fault was suspected at a sample of the chunk being gathered."""
        return self._suspected

    @property
    def model(self) -> IdentifiedModel:
        """The tracked model (the same object until the estimate learns again)."""
        identifier = self.detector.identifier
        if self._model is None or self._model[0] != identifier.time:  # NaN: never kept
            self._model = (identifier.time, identifier.as_model())
        return self._model[1]

    def push(
        self, time: float, reading: Mapping[str, float], *, suspected: bool,
        row: tuple[float, ...] | None = None,
    ) -> TrackingUpdate | None:
        """Take one sample (``row``: its readings in :attr:`source` order, if already
        read); every ``period`` seconds learn the chunk and report."""
        if self.started is None:
            self.started = time
        if row is None:
            get, nan = reading.get, math.nan
            row = tuple([float(get(c, nan)) for c in self.source])
        self._rows.append((time, row))
        self._suspected |= suspected
        if len(self._rows) < self.chunk_samples:
            return None
        # The chunk's columns by name (no table: the identification reads arrays).
        table = np.array([v for _, v in self._rows], dtype=float).reshape(len(self._rows), -1)
        chunk = {"time": np.array([t for t, _ in self._rows], dtype=float),
                 **{c: table[:, k] for c, k in zip(self._instruments, self._pick, strict=True)}}
        frozen = self._suspected and not self.adapting
        self._rows, self._suspected = [], False
        change = self.detector.update(chunk, sensor_fault_suspected=frozen)
        adapted = False
        if self.adapting:
            change = None
            if time - self.started >= self.options.adaptation_time:
                self.detector.accept()
                self.adapting, adapted = False, True
        started = change is not None and not self._standing
        if change is not None or frozen:
            self._quiet_since = None
        elif self._standing and self._quiet_since is None:
            self._quiet_since = time
        ended = self._quiet_since is not None and (
            time - self._quiet_since >= self.options.persistence
        )
        if started:
            self._standing = True
        if ended:
            self._standing, self._quiet_since = False, None
        return TrackingUpdate(self.model, adapted, change, started, ended)

    def room(self) -> int:
        """Samples :meth:`keep` may take before the one that completes the chunk."""
        return max(self.chunk_samples - len(self._rows) - 1, 0)

    def keep(self, rows: list[tuple[float, tuple[float, ...]]], *, suspected: bool) -> None:
        """Take samples that complete no chunk, as :meth:`push` would one by one (their
        readings in :attr:`source` order; ``suspected`` at any of them)."""
        self._rows.extend(rows)
        self._suspected |= suspected

    def accept(self) -> None:
        """The plant did change: the tracked model becomes the reference."""
        self._model = None
        self.detector.accept()
        self._standing, self._quiet_since = False, None

    def get_state(self) -> dict[str, Any]:
        """JSON-ready memory, for checkpoints."""
        return {
            "detector": self.detector.get_state(),
            "adapting": self.adapting,
            "started": self.started,
            "rows": [[t, [values[k] if math.isfinite(values[k]) else None
                          for k in self._pick]] for t, values in self._rows],
            "suspected": self._suspected,
            "standing": self._standing,
            "quiet_since": self._quiet_since,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state`."""
        self._model = None
        self.detector.set_state(state["detector"])
        self.adapting = bool(state["adapting"])
        self.started = state["started"]
        self._rows = []
        for t, values in state["rows"]:  # kept by the identification's columns
            row = [math.nan] * len(self.source)
            for k, v in zip(self._pick, values, strict=True):
                row[k] = math.nan if v is None else float(v)
            self._rows.append((float(t), tuple(row)))
        self._suspected = bool(state["suspected"])
        self._standing = bool(state["standing"])
        self._quiet_since = state["quiet_since"]
