"""The supervisor's on-line identification: from the stream's step test, adapted, tracked.

Half of :class:`~dpfdi.supervisor.scheduler.Supervisor`, which the state machine's half
calls: a model identified from the stream's opening step test when there is none
(:meth:`_identify`); the model adapted to the operating condition and tracked
(:meth:`_track`, through :class:`~dpfdi.supervisor.tracking.Tracker`, with block means
under an unmeasured load); process parameter changes as events and low-priority alarms
(:meth:`_report_change`); a model mismatch adapted anew beside supervision
(:meth:`_readapt`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Mapping
from typing import Any

import pandas as pd

from dpfdi.detect.settings import DetectionSettings
from dpfdi.errors import DpfdiError
from dpfdi.identify.fit import identify
from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.system import System
from dpfdi.rules.twin_sets import twin_sets
from dpfdi.supervisor.monitor import Monitor
from dpfdi.supervisor.options import Phase, SupervisorOptions
from dpfdi.supervisor.tracking import Tracker, TrackingUpdate

__all__ = ["ModelAdaptation"]

#: Phases in which a sensor fault is known: the tracker's chunk is frozen.
_FAULT_PHASES = frozenset({Phase.FAULT_DETECTED, Phase.AWAITING_REPAIR})


class ModelAdaptation(ABC):
    """The on-line identification of a :class:`~dpfdi.supervisor.scheduler.Supervisor`."""

    # The supervisor's state this half reads and writes (set by the supervisor).
    system: System
    base_system: System
    model: IdentifiedModel | None
    settings: DetectionSettings
    options: SupervisorOptions
    monitor: Monitor | None
    tracker: Tracker | None
    phase: Phase
    detected_at: float | None
    history: deque[tuple[float, tuple[float, ...]]]
    columns: tuple[str, ...]
    _process_key: str

    # The state machine's half, which the supervisor gives.
    @abstractmethod
    def emit(self, time: float, kind: str, message: str, **extra: Any) -> None:
        """Queue an event."""

    @abstractmethod
    def _enter(self, phase: Phase, time: float, reason: str) -> None:
        """Move the state machine to ``phase``."""

    @abstractmethod
    def _alarm(self, key: str, kind: str, time: float, message: str, sensor: str | None,
               repeat: bool = False) -> None:
        """Raise (or refresh) the alarm ``key``."""

    @abstractmethod
    def _clear(self, key: str, time: float, reason: str) -> None:
        """The alarm ``key``'s condition is gone."""

    @abstractmethod
    def _restart(self, time: float, reason: str) -> None:
        """Start the tests afresh with the current model (a safe check)."""

    def _track(self, time: float, reading: Mapping[str, float],
               row: tuple[float, ...] | None = None) -> None:
        """Give the tracker the sample (``row``: the readings in the system's order)."""
        assert self.tracker is not None
        # The chunk is frozen if a fault was suspected at any of its samples: once it is,
        # the monitor need not be asked again.
        tracker = self.tracker
        suspected = tracker.suspected or self.phase in _FAULT_PHASES or (
            self.monitor is not None and self.monitor.suspicious())
        update = tracker.push(time, reading, suspected=suspected, row=row)
        if update is None:
            return
        self.model = update.model
        if self.monitor is not None and self.monitor.sets is None:
            # Under an unmeasured load only twins are tested: they need no tracked model,
            # and a model that moves under their whitening is one more thing to move.
            self.monitor.model = update.model
        if update.adapted:
            since = time if self.tracker.started is None else self.tracker.started
            self.emit(time, "identification", "model adapted to the operating condition over "
                      f"{time - since:.0f} s",
                      parameters=update.model.parameters)
            if self.monitor is None:
                self._restart(time, "model adapted to the operating condition")
            elif self.monitor.model_checks_paused:
                self.monitor.resume_model_checks()  # adapted beside supervision
        self._report_change(time, update)

    def _report_change(self, time: float, update: TrackingUpdate) -> None:
        change = update.change
        if update.started and change is not None:
            lines = change.describe().splitlines()
            message = "; ".join(line.strip() for line in lines)
            self.emit(time, "process-change", message, function=change.function,
                      change=change.to_dict())
            self._alarm(self._process_key, "process-change", time, lines[0], None)
        elif update.ended:
            self.emit(time, "process-change", "the process parameters are back at the reference",
                      function=None)
            self._clear(self._process_key, time, "the process parameters are back at the reference")

    def _readapt(self, time: float) -> None:
        """Only groups of different functions disagree, every sensor with its twin agrees:
        the model, not a sensor, left the operating point it was adapted to."""
        assert self.model is not None and self.options.tracking is not None
        reason = ("model mismatch: the functions disagree while each agrees with its twin "
                  "group and every sensor with its twin")
        self.emit(time, "identification", f"{reason}; adapting the model to this operating "
                  "point", reason="model mismatch")
        self.tracker = self._tracker()
        assert self.monitor is not None
        # Beside supervision: the tests only a sensor fails go on; the model checks wait.
        self.monitor.pause_model_checks()
        self.detected_at = None
        self._enter(Phase.SUPERVISING, time, f"{reason}; the model is adapted anew while the "
                    "twins, the groups of one function, freeze and range tests go on")

    def _identify(self, time: float) -> None:
        if time - self.history[0][0] < self.options.identification_time:
            return
        table = pd.DataFrame([v for _, v in self.history], columns=list(self.columns))
        table.insert(0, "time", [t for t, _ in self.history])
        try:
            self.model = identify(table.dropna(), self.base_system, source="stream",
                                  smoother_width=self.options.smoother_width)
        except DpfdiError as error:
            self.emit(time, "identification", f"identification failed ({error}); waiting for a "
                      "step test", reason=str(error))
            self.history.clear()
            return
        self.emit(time, "identification", f"model identified from {len(table)} samples",
                  parameters=self.model.parameters)
        self._restart(time, "model identified")

    def _under_load(self) -> bool:
        """Diagnosis under an unmeasured load: only twins tested, the load left free."""
        return self.settings.unmeasured_load and twin_sets(self.system) is not None

    def _tracker(self, *, adapted: bool = False) -> Tracker:
        assert self.model is not None and self.options.tracking is not None
        return Tracker(self.system, self.model, self.options.tracking, adapted=adapted,
                       unmeasured_load=self._under_load())
