"""The FDI scheduler of the paper's Fig. 2, as an explicit state machine.

identifying (no valid model: learn one from the stream's step test) →
[adapting (with on-line identification: the model is fitted to the operating
condition, see :mod:`~dpfdi.supervisor.tracking`)] → safe-check (every test
consistent for ``confirmation_time``) → supervising →
fault-detected (a test alarmed; the rule matrix and the twins are followed until
one device explains them, or ``horizon`` passes) → either reconfiguration (the
variable has a spare instrument: it replaces the faulty one, a low-priority
alarm, supervision goes on) or awaiting-repair (a high-priority alarm; the
operator repairs and acknowledges) → safe-check again. Every transition is an
:class:`~dpfdi.supervisor.events.Event` with its reason.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from dpfdi.detect.settings import DetectionSettings
from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.system import System
from dpfdi.rules.decision import decide
from dpfdi.supervisor.adaptation import ModelAdaptation
from dpfdi.supervisor.alarms import AlarmManager, Priority
from dpfdi.supervisor.bulk import keep_for_validation
from dpfdi.supervisor.checkpoint import restore_supervisor, supervisor_state
from dpfdi.supervisor.estimate import estimate_fault
from dpfdi.supervisor.events import Event, Evidence
from dpfdi.supervisor.monitor import Monitor
from dpfdi.supervisor.options import (
    DEFAULT_PRIORITIES,
    Phase,
    PlantDescription,
    SupervisorOptions,
    TrackingOptions,
)
from dpfdi.supervisor.tracking import Tracker
from dpfdi.supervisor.validated import ValidatedSignal, validate

__all__ = ["DEFAULT_PRIORITIES", "Phase", "PlantDescription", "Supervisor", "SupervisorOptions"]


#: After an isolation, the fault's type and size are estimated again on this much more data [s].
REFINEMENT_DELAY = 60.0


class Supervisor(ModelAdaptation):
    """Runs the FDI on a stream of samples; emits events, keeps the alarm list.

    Built from a configuration by :meth:`from_config` (as ``dpfdi run`` builds it);
    :meth:`update` consumes one sample and returns the events it caused.
    """

    @classmethod
    def from_config(
        cls,
        config: PlantDescription,
        model: IdentifiedModel | None = None,
        *,
        source: str | None = None,
        confirmation_time: float = 60.0,
        tracking: bool | TrackingOptions | None = None,
        vessel: bool = False,
        alarms: AlarmManager | None = None,
    ) -> Supervisor:
        """The supervisor of a configured plant.

        Parameters
        ----------
        config
            The plant's configuration (:func:`dpfdi.load_config`).
        model
            The identified model; ``None`` identifies one from the stream's step test.
        source
            Name in events and alarms (default: the configuration's system name).
        confirmation_time
            Seconds every test must stay consistent before supervision starts.
        tracking
            On-line identification on or off (default: the configuration's).
        vessel
            One thruster of a vessel (on-line identification on by default).
        alarms
            A shared alarm list (several supervisors in one process).
        """
        options = config.supervisor_options(source=source, confirmation_time=confirmation_time,
                                            tracking=tracking, vessel=vessel)
        return cls(config.system(), model, config.detection(), options, alarms)

    def __init__(
        self,
        system: System,
        model: IdentifiedModel | None,
        settings: DetectionSettings | None = None,
        options: SupervisorOptions | None = None,
        alarms: AlarmManager | None = None,
    ) -> None:
        if model is not None:
            model.check_against(system)
        self.base_system = system
        self.system = system
        self.model = model
        self.settings = settings or DetectionSettings()
        self.options = options or SupervisorOptions()
        self.alarms = alarms if alarms is not None else AlarmManager()
        self.monitor: Monitor | None = None
        self.tracker: Tracker | None = None
        self._process_key = f"{self.options.source}/process-change"
        self.phase = Phase.IDENTIFYING
        self.substitutions: list[tuple[str, str]] = []
        self.fault_device: str | None = None
        self.fault_alarm: str | None = None
        self.detected_at: float | None = None
        self.refine_at: float | None = None
        self.phase_since = 0.0
        self.last_time: float | None = None
        self.rejected = 0
        self.communication_lost = False
        self.sequence = 0
        self.pending: list[Event] = []
        self._latest: list[ValidatedSignal] = []
        #: The last sample's inputs of :func:`validate`, until :attr:`latest` is read.
        self._to_validate: tuple[Any, ...] | None = None
        self._health_key: tuple[Any, ...] | None = None
        self._health_sets: tuple[set[str], set[str]] = (set(), set())
        self.history: deque[tuple[float, tuple[float, ...]]] = deque()
        self.columns = tuple(system.instruments)
        self._started = False

    @property
    def latest(self) -> list[ValidatedSignal]:
        """The validated signals of the last sample (:func:`validate`).

        Computed when first read: the historian records them once a second and the
        operator station shows the latest, so the samples in between need none.
        """
        if self._to_validate is not None:
            self._latest, self._to_validate = validate(*self._to_validate), None
        return self._latest

    # -- events ----------------------------------------------------------------------------
    def emit(self, time: float, kind: str, message: str, **extra: Any) -> None:
        sensor = extra.pop("sensor", None)
        self.sequence += 1
        self.pending.append(
            Event(time, kind, self.options.source, message, sensor, extra, self.sequence)
        )

    def drain(self) -> list[Event]:
        """Events since the last call, in order."""
        events, self.pending = self.pending, []
        return events

    def update(self, time: float, reading: Mapping[str, float]) -> list[Event]:
        """Consume one sample; the events since the last call, in order.

        ``reading`` maps instrument names to values; a missing or NaN value is no
        reading. Equal to :meth:`step` then :meth:`drain`.
        """
        self.step(time, reading)
        return self.drain()

    def get_state(self) -> dict[str, Any]:
        """JSON-ready state of the supervisor, its tests and its alarm list (a checkpoint)."""
        return supervisor_state(self)

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state` (a supervisor built with the same system and
        options): after ``kill -9`` and a restart, exactly where it stopped."""
        restore_supervisor(self, state)
        self._latest, self._to_validate = [], None

    def _enter(self, phase: Phase, time: float, reason: str) -> None:
        self.emit(time, "state", f"{self.phase} → {phase}: {reason}",
                  previous=str(self.phase), state=str(phase), reason=reason)
        self.phase = phase
        self.phase_since = time

    def _alarm(self, key: str, kind: str, time: float, message: str, sensor: str | None,
               repeat: bool = False) -> None:
        priority = self.options.priorities.get(kind, Priority.MEDIUM)
        for t in self.alarms.activate(key, time=time, source=self.options.source, sensor=sensor,
                                      kind=kind, priority=priority, message=message,
                                      repeat=repeat):
            self.emit(time, "alarm", message, sensor=sensor, transition=t.to_dict())

    def _clear(self, key: str, time: float, reason: str) -> None:
        for t in self.alarms.clear(key, time=time, reason=reason):
            self.emit(time, "alarm", reason, transition=t.to_dict())

    # -- operator ----------------------------------------------------------------------------
    def acknowledge(
        self, alarm_id: int, *, operator: str, time: float, comment: str = "",
        recorded: bool = False,
    ) -> None:
        """The operator acknowledges an alarm; for the pending sensor fault this also says
        the repair is done, and the scheduler returns to the safe-condition check.

        ``recorded``: the acknowledgment's event and transition are already in the store
        (written by ``dpfdi ack``), so none is emitted again.
        """
        alarm = self.alarms.get(alarm_id)
        for t in self.alarms.acknowledge(alarm_id, operator=operator, time=time, comment=comment):
            if not recorded:
                self.emit(time, "alarm", f"{operator} acknowledged alarm {alarm_id}",
                          sensor=alarm.sensor, transition=t.to_dict())
        if self.phase is Phase.AWAITING_REPAIR and alarm.key == self.fault_alarm:
            self._restart(time, f"{operator} acknowledged alarm {alarm_id} after repair")
        if alarm.key == self._process_key and self.tracker is not None:
            self.tracker.accept()
            self._clear(alarm.key, time, f"{operator} accepted the changed plant as the reference")

    # -- data --------------------------------------------------------------------------------
    def step(self, time: float, reading: Mapping[str, float]) -> None:
        """Consume one sample."""
        if not self._started:
            self._started = True
            self.phase_since = time
            if self.model is None:
                self.emit(time, "state", "no valid model: identifying from the stream's step test",
                          state=str(Phase.IDENTIFYING), reason="no model")
            else:
                self._restart(time, "a valid model is loaded")
        if self.last_time is not None and time <= self.last_time:
            self.rejected += 1
            self.emit(time, "warning", f"sample at t = {time:g} s rejected: time does not increase "
                      f"(previous {self.last_time:g} s); {self.rejected} rejected so far",
                      rejected=self.rejected)
            return
        period = 1.0 / (self.model.sample_rate if self.model else 10.0)
        if self.last_time is not None:
            gap = time - self.last_time
            if gap > self.options.communication_timeout:
                self._lose(self.last_time + self.options.communication_timeout)
            elif gap > 1.5 * period and self.monitor is not None:
                for k in range(1, int(round(gap / period))):
                    self._sample(self.last_time + k * period, {})
        if self.communication_lost:
            self.communication_lost = False
            self._clear(f"{self.options.source}/communication-loss", time,
                        "samples arrive again")
            if self.phase in (Phase.SAFE_CHECK, Phase.SUPERVISING, Phase.FAULT_DETECTED):
                self._restart(time, "communication restored: the tests start afresh")
        self.last_time = time
        if self.options.offsets:
            offsets = self.options.offsets
            reading = {name: value - offsets.get(name, 0.0) for name, value in reading.items()}
        self._sample(time, reading)

    def tick(self, now: float) -> None:
        """Check the communication timeout when no sample arrives (live sources)."""
        if self.last_time is not None and now - self.last_time > self.options.communication_timeout:
            self._lose(self.last_time + self.options.communication_timeout)

    def _lose(self, time: float) -> None:
        if self.communication_lost:
            return
        self.communication_lost = True
        self._alarm(f"{self.options.source}/communication-loss", "communication-loss", time,
                    f"no sample for {self.options.communication_timeout:g} s", None)

    def _sample(self, time: float, reading: Mapping[str, float]) -> None:
        get, nan = reading.get, math.nan
        values = tuple([float(get(c, nan)) for c in self.columns])
        history = self.history
        history.append((time, values))
        phase = self.phase
        if phase is Phase.IDENTIFYING:
            self._identify(time)
            return
        horizon = self.options.history
        while time - history[0][0] > horizon:
            history.popleft()
        if self.tracker is not None:
            self._track(time, reading, values if self.tracker.source == self.columns else None)
            if self.phase is Phase.ADAPTING:
                return
        monitor = self.monitor
        assert monitor is not None
        found = monitor.push(time, reading)
        for evidence in found:
            self._evidence(evidence)
        if found or self.phase is not Phase.SUPERVISING or self.refine_at is not None:
            self._advance(time)  # supervising, nothing found, nothing to refine: no change
            monitor = self.monitor
            if monitor is None:  # re-adapting the model: no tests, no validated signals
                self._latest, self._to_validate = [], None
                return
        keep_for_validation(self, time, reading, monitor)

    def _evidence(self, evidence: Evidence) -> None:
        self.emit(evidence.time, "evidence", f"{evidence.kind} {evidence.key}: {evidence.test} "
                  f"test alarmed", sensor=evidence.key if evidence.kind != "pair" else None,
                  evidence=evidence.to_dict())
        if self.phase in (Phase.SAFE_CHECK, Phase.SUPERVISING):
            self.detected_at = evidence.time
            self._enter(Phase.FAULT_DETECTED, evidence.time,
                        f"{evidence.kind} {evidence.key} inconsistent ({evidence.test} test)")
        if evidence.kind == "range" and self.phase is Phase.FAULT_DETECTED:
            self._isolated(evidence.key, evidence.time, "range", "reading outside its valid range")

    def _advance(self, time: float) -> None:
        assert self.monitor is not None
        confirmed = time - self.phase_since >= self.options.confirmation_time
        if self.phase is Phase.SAFE_CHECK and confirmed:
            if self.fault_alarm is not None:
                self._clear(self.fault_alarm, time, "the repaired sensor is consistent again")
                self.fault_alarm = None
                self.fault_device = None
            self._enter(Phase.SUPERVISING, time,
                        f"every check consistent for {self.options.confirmation_time:g} s")
        if self.refine_at is not None and time >= self.refine_at:
            self.refine_at = None
            fault = self._identify_fault(self.fault_device) if self.fault_device else None
            if fault is not None and self.fault_device is not None:
                unit = self.options.units.get(self.fault_device, "")
                line = fault.describe(self.fault_device, unit)
                self.emit(time, "fault-estimate", f"refined: {line}",
                          sensor=self.fault_device, fault_type=fault.kind,
                          fault_parameters=fault.to_dict())
                if self.fault_alarm is not None:  # the crew sees the best estimate
                    for t in self.alarms.refine(self.fault_alarm, time=time, message=line):
                        self.emit(time, "alarm", t.reason, sensor=self.fault_device,
                                  transition=t.to_dict())
        if self.phase is not Phase.FAULT_DETECTED:
            return
        decision = self.monitor.several_faults() or decide(
            self.system, self.monitor.matrix(), self.monitor.disagreeing_pairs(),
            self.monitor.frozen_devices(), matrix_since=self.monitor.first_pair_time,
            device_since=self.monitor.device_since)
        if decision.status == "isolated" and decision.device is not None:
            self._isolated(decision.device, time, None, decision.reason)
        elif decision.status == "ambiguous" or (
            self.detected_at is not None and time - self.detected_at > self.settings.horizon
        ):
            if self.tracker is not None and self.monitor.model_mismatch():
                self._readapt(time)
                return
            if not decision.candidates:  # the devices that moved, when the groups do not say
                moved = {d for pair in self.monitor.disagreeing_pairs() for d in pair}
                decision = replace(decision, candidates=tuple(
                    sorted(moved | self.monitor.frozen_devices())))
            candidates = ", ".join(decision.candidates) or (
                ", ".join(self.system.groups[decision.group].devices)
                if decision.group is not None else "not narrowed by the evidence")
            reason = decision.reason or "no single device explains the evidence"
            self.emit(time, "verdict", f"ambiguous: {reason}", status="ambiguous",
                      candidates=list(decision.candidates), matrix=self.monitor.matrix().tolist())
            self.fault_alarm = f"{self.options.source}/ambiguous/sensor-fault"
            self._alarm(self.fault_alarm, "sensor-fault", time,
                        f"sensor fault, device not isolable (candidates: {candidates})", None,
                        repeat=True)
            self._enter(Phase.AWAITING_REPAIR, time, "ambiguous verdict")

    def _isolated(self, device: str, time: float, kind: str | None, reason: str) -> None:
        assert self.monitor is not None
        fault = self._identify_fault(device) if kind is None else None
        fault_type = kind or (fault.kind if fault else None)
        group = next((g.name for g in self.system.groups if device in g.devices), None)
        unit = self.options.units.get(device, "")
        description = (fault.describe(device, unit) if fault else
                       f"{device}: {reason}" if kind == "range" else
                       f"{device}: sensor fault, type and size not estimated")
        self.emit(time, "verdict", f"isolated {description}", sensor=device, status="isolated",
                  faulty_group=group, faulty_device=device, fault_type=fault_type,
                  fault_parameters=fault.to_dict() if fault else {},
                  matrix=self.monitor.matrix().tolist(), reason=reason)
        spare = self.system.spare_for(device, frozenset(d for d, _ in self.substitutions))
        if spare is not None:
            self.substitutions.append((device, spare))
            self.system = self.system.substitute(device, spare)
            key = f"{self.options.source}/{device}/reconfigured"
            self._alarm(key, "reconfigured", time, f"{device} discarded, {spare} used instead",
                        device)
            self.emit(time, "reconfiguration", f"{device} replaced by {spare}", sensor=device,
                      spare=spare)
            self.monitor = Monitor(self.model, self.system, self.settings, self.options.ranges)  # type: ignore[arg-type]
            if self.options.tracking is not None and self.model is not None:
                self.tracker = self._tracker(adapted=True)
            self._enter(Phase.SUPERVISING, time, f"reconfigured: {spare} replaces {device}")
            return
        self.fault_device = device
        self.refine_at = time + REFINEMENT_DELAY if fault is not None else None
        self.fault_alarm = f"{self.options.source}/{device}/{kind or 'sensor-fault'}"
        self._alarm(self.fault_alarm, kind or "sensor-fault", time, description, device,
                    repeat=True)
        self._enter(Phase.AWAITING_REPAIR, time, f"{device} isolated; waiting for repair")

    def _identify_fault(self, device: str) -> Any:
        return estimate_fault(device, self.system, self.model, self.monitor, self.history,
                              self.columns, self.detected_at)

    def _restart(self, time: float, reason: str) -> None:
        assert self.model is not None
        if self.options.tracking is not None and self.tracker is None:
            self.tracker = self._tracker()
            if self._under_load():
                # Only twins are tested, with the model they started with: the model is
                # adapted beside supervision, which never stops for it.
                reason = f"{reason}; adapting it to the operating condition beside supervision"
            else:
                self.monitor = None
                self._enter(Phase.ADAPTING, time,
                            f"{reason}; adapting it to the operating condition")
                return
        self.monitor = Monitor(self.model, self.system, self.settings, self.options.ranges)
        self.detected_at = None
        self._enter(Phase.SAFE_CHECK, time, reason)
