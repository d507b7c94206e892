"""ISA-18.2 alarm management: alarm states, priorities and the alarm list.

An alarm is a configured tag named by its key (``"T1/ia_r/sensor-fault"``) whose record follows
the ISA-18.2 / IEC 62682 state machine. The presence of the condition (``active``) is tracked
apart from the state, so an alarm shelved, suppressed or out of service while its condition
persists comes back unacknowledged, and one whose condition went away meanwhile comes back
normal. Shelved, suppressed and out of service exclude each other: the one applied last holds,
except that only a return to service ends out of service. A shelf ends at a time, or (one-shot
shelving) when the alarm's condition clears. Times are seconds handed in by the
caller; no clock is read, so replaying the same calls gives the same records.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from operator import attrgetter
from typing import Any

from dpfdi.errors import AlarmError
from dpfdi.supervisor.alarm_records import (
    STANDING_STATES,
    Alarm,
    AlarmState,
    AlarmTransition,
    Priority,
    enum_member,
)

__all__ = [
    "LONGEST_SHELF", "STANDING_STATES", "Alarm", "AlarmError", "AlarmManager", "AlarmState",
    "AlarmTransition", "Priority",
]

#: Version of the dictionary written by :meth:`AlarmManager.get_state`.
SNAPSHOT_VERSION = 1


#: What every alarm operation returns: the transitions it caused, in order.
Transitions = list[AlarmTransition]


def _label(alarm: Alarm) -> str:
    return f"alarm {alarm.id} ({alarm.key})"


#: The longest shelf [s], one-shot shelves included: a shelved alarm comes back within a watch.
LONGEST_SHELF = 12 * 3600.0


class AlarmManager:
    """The alarm list: one record per key and every change of state.

    Ids are 1, 2, 3, … in order of first activation; a key keeps its id for
    life. Condition and design calls (``activate``, ``clear``, ``suppress``,
    ``unsuppress``) take the key and are idempotent, so the supervisor may
    repeat them every cycle; operator calls take the id and raise
    :class:`AlarmError` when the alarm's state does not allow them. Every call
    returns the transitions it caused, empty when the state did not change.

    Examples
    --------
    >>> manager = AlarmManager()
    >>> raised = manager.activate("T1/ia_r/sensor-fault", time=10.0, source="T1", sensor="ia_r",
    ...                           kind="sensor-fault", priority=Priority.HIGH,
    ...                           message="ia_r disagrees with its twin")
    >>> [(t.alarm_id, t.to_state.value) for t in raised]
    [(1, 'active-unacknowledged')]
    >>> manager.acknowledge(1, operator="dpo", time=12.0)[0].to_state.value
    'active-acknowledged'
    >>> manager.clear("T1/ia_r/sensor-fault", time=20.0, reason="ia_r agrees again")[0].to_state
    <AlarmState.NORMAL: 'normal'>
    >>> manager.standing()
    []
    >>> AlarmManager.from_state(manager.get_state()).alarms() == manager.alarms()
    True
    """

    def __init__(self) -> None:
        self._alarms: dict[str, Alarm] = {}
        self._keys: dict[int, str] = {}
        self._next_id = 1

    def get(self, alarm_id: int) -> Alarm:
        """The alarm with this id; :class:`AlarmError` if there is none."""
        key = self._keys.get(alarm_id)
        if key is None:
            raise AlarmError(f"no alarm with id {alarm_id}")
        return self._alarms[key]

    def by_key(self, key: str) -> Alarm | None:
        """The alarm with this key, or ``None`` if it was never activated."""
        return self._alarms.get(key)

    def alarms(self) -> list[Alarm]:
        """Every alarm, sorted by id."""
        return sorted(self._alarms.values(), key=attrgetter("id"))

    def standing(self) -> list[Alarm]:
        """Alarms that need the operator (active or unacknowledged), sorted by id."""
        return [alarm for alarm in self.alarms() if alarm.state in STANDING_STATES]

    def activate(
        self, key: str, *, time: float, source: str, sensor: str | None, kind: str,
        priority: Priority, message: str, repeat: bool = False,
    ) -> Transitions:
        """The condition is present: annunciate the alarm unless it is hidden.

        The description (source, sensor, kind, priority, message) is refreshed
        from every call; the key is the alarm's identity. ``repeat``: a new occurrence
        of the condition (a second verdict after the operator acknowledged the first and
        repaired): an acknowledged alarm is annunciated again, so it can be acknowledged.
        """
        if not key:
            raise AlarmError("an alarm key must not be empty")
        priority = enum_member(Priority, priority, f"alarm {key}: priority")
        alarm = self._alarms.get(key)
        if alarm is None:
            alarm = Alarm(self._next_id, key, source, sensor, kind, priority, AlarmState.NORMAL,
                          False, message, None, None, None, None, time)
            self._alarms[key] = alarm
            self._keys[alarm.id] = key
            self._next_id += 1
        raised_at = alarm.raised_at if alarm.active else time
        described = dataclasses.replace(alarm, source=source, sensor=sensor, kind=kind,
                                        priority=priority, message=message, active=True,
                                        raised_at=raised_at)
        again = repeat and alarm.state is AlarmState.ACKNOWLEDGED
        if again or alarm.state in (AlarmState.NORMAL, AlarmState.RETURNED_UNACKNOWLEDGED):
            reason = f"raised again: {message}" if again else message
            return self._move(described, AlarmState.UNACKNOWLEDGED, time=time, reason=reason,
                              acknowledged_by=None, acknowledged_at=None,
                              acknowledged_wall_time=None)
        self._update(described, time)
        return []

    def refine(self, key: str, *, time: float, message: str) -> Transitions:
        """A better description of a standing alarm's condition (its fault estimate, refined).

        The message changes in place, the state does not; the returned transition (from
        and to the same state) keeps the refinement in the alarm's history.
        """
        alarm = self._require_key(key)
        if alarm.message == message:
            return []
        self._update(dataclasses.replace(alarm, message=message), time)
        return [AlarmTransition(alarm.id, alarm.key, time, alarm.state, alarm.state,
                                f"refined: {message}", None)]

    def clear(self, key: str, *, time: float, reason: str) -> Transitions:
        """The condition is gone; a key that was never activated has nothing to clear."""
        alarm = self._alarms.get(key)
        if alarm is None or not alarm.active:
            return []
        cleared = dataclasses.replace(alarm, active=False)
        if alarm.state is AlarmState.SHELVED and alarm.shelved_until_clear:
            return self._move(cleared, AlarmState.NORMAL, time=time,
                              reason=f"one-shot shelf ended, the condition cleared: {reason}")
        if alarm.state is AlarmState.UNACKNOWLEDGED:
            return self._move(cleared, AlarmState.RETURNED_UNACKNOWLEDGED, time=time, reason=reason)
        if alarm.state is AlarmState.ACKNOWLEDGED:
            return self._move(cleared, AlarmState.NORMAL, time=time, reason=reason)
        self._update(cleared, time)
        return []

    def acknowledge(
        self, alarm_id: int, *, operator: str, time: float, comment: str = "",
        wall_time: str | None = None,
    ) -> Transitions:
        """The operator acknowledges an unacknowledged alarm (``wall_time``: when, UTC)."""
        alarm, name = self._operated(alarm_id, operator)
        targets = {
            AlarmState.UNACKNOWLEDGED: AlarmState.ACKNOWLEDGED,
            AlarmState.RETURNED_UNACKNOWLEDGED: AlarmState.NORMAL,
        }
        if alarm.state not in targets:
            problem = {
                AlarmState.NORMAL: "is not in alarm",
                AlarmState.ACKNOWLEDGED: "is already acknowledged",
            }.get(alarm.state, f"is {alarm.state.value} and cannot be acknowledged")
            raise AlarmError(f"{_label(alarm)} {problem}")
        return self._move(alarm, targets[alarm.state], time=time, reason=comment or "acknowledged",
                          operator=name, acknowledged_by=name, acknowledged_at=time,
                          acknowledged_wall_time=wall_time, wall_time=wall_time)

    def stamp_acknowledgment(self, alarm_id: int, *, time: float, wall_time: str) -> None:
        """Record when the operator acted on an acknowledgment applied later (stream, UTC)."""
        alarm = self.get(alarm_id)
        if alarm.acknowledged_by is not None:
            self._alarms[alarm.key] = dataclasses.replace(
                alarm, acknowledged_at=time, acknowledged_wall_time=wall_time)

    def shelve(self, alarm_id: int, *, operator: str, time: float, until: float) -> Transitions:
        """The operator hides the alarm until ``until`` (see :meth:`tick`)."""
        alarm, name = self._shelvable(alarm_id, operator)
        if not until > time:
            raise AlarmError(f"{_label(alarm)}: a shelf until {until:g} s ends before {time:g} s")
        return self._move(alarm, AlarmState.SHELVED, time=time, reason=f"shelved until {until:g} s",
                          operator=name, shelved_until=until)

    def shelve_until_clear(self, alarm_id: int, *, operator: str, time: float) -> Transitions:
        """One-shot shelving: the alarm is hidden until its condition clears (see :meth:`clear`),
        and at the latest for :data:`LONGEST_SHELF` (see :meth:`tick`), so that a shelved alarm
        comes back within a watch even if its condition stays (Part 9's MaxTimeShelved).

        Only an alarm whose condition is present can be shelved so: one already clear would
        come back at once.
        """
        alarm, name = self._shelvable(alarm_id, operator)
        if not alarm.active:
            raise AlarmError(f"{_label(alarm)}: its condition is gone, so a shelf until it "
                             "clears would end at once")
        return self._move(alarm, AlarmState.SHELVED, time=time, reason="shelved until it clears",
                          operator=name, shelved_until=time + LONGEST_SHELF,
                          shelved_until_clear=True)

    def unshelve(self, alarm_id: int, *, operator: str, time: float) -> Transitions:
        """The operator ends a shelf before it expires."""
        alarm, name = self._require(alarm_id, operator, AlarmState.SHELVED)
        return self._return(alarm, time, "unshelved", name)

    def tick(self, time: float) -> Transitions:
        """Return every alarm whose shelf has expired by ``time``, in order of id."""
        transitions: Transitions = []
        for alarm in self.alarms():
            expiry = alarm.shelved_until
            if alarm.state is AlarmState.SHELVED and expiry is not None and expiry <= time:
                reason = f"shelf expired at {expiry:g} s"
                transitions += self._return(alarm, time, reason, None)
        return transitions

    def suppress(self, key: str, *, time: float, reason: str) -> Transitions:
        """Suppress the alarm by design; it overrides a shelf, not out of service."""
        alarm = self._require_key(key)
        if alarm.state in (AlarmState.SUPPRESSED, AlarmState.OUT_OF_SERVICE):
            return []
        return self._move(alarm, AlarmState.SUPPRESSED, time=time, reason=reason)

    def unsuppress(self, key: str, *, time: float, reason: str) -> Transitions:
        """End a suppression by design; nothing happens if the alarm is not suppressed."""
        alarm = self._require_key(key)
        if alarm.state is not AlarmState.SUPPRESSED:
            return []
        return self._return(alarm, time, reason, None)

    def remove_from_service(self, alarm_id: int, *, operator: str, time: float) -> Transitions:
        """The operator takes the alarm out of service (e.g. for maintenance)."""
        alarm, name = self._operated(alarm_id, operator)
        if alarm.state is AlarmState.OUT_OF_SERVICE:
            raise AlarmError(f"{_label(alarm)} is already out of service")
        reason = "removed from service"
        return self._move(alarm, AlarmState.OUT_OF_SERVICE, time=time, reason=reason, operator=name)

    def return_to_service(self, alarm_id: int, *, operator: str, time: float) -> Transitions:
        """The operator puts an out-of-service alarm back in service."""
        alarm, name = self._require(alarm_id, operator, AlarmState.OUT_OF_SERVICE)
        return self._return(alarm, time, "returned to service", name)

    def get_state(self) -> dict[str, Any]:
        """JSON-ready state of the whole list, for :meth:`set_state` after a restart."""
        alarms = [alarm.to_dict() for alarm in self.alarms()]
        return {"version": SNAPSHOT_VERSION, "next_id": self._next_id, "alarms": alarms}

    def set_state(self, state: Mapping[str, Any]) -> None:
        """The alarm list exactly as :meth:`get_state` saw it, id counter included (the
        list is left as it was when the state is refused)."""
        if state.get("version") != SNAPSHOT_VERSION:
            version = state.get("version")
            raise AlarmError(f"alarm snapshot version {version!r}; expected {SNAPSHOT_VERSION}")
        alarms: dict[str, Alarm] = {}
        keys: dict[int, str] = {}
        for record in state.get("alarms", []):
            alarm = Alarm.from_dict(record)
            if alarm.id in keys or alarm.key in alarms:
                raise AlarmError(f"alarm snapshot holds alarm {alarm.id} ({alarm.key}) twice")
            alarms[alarm.key] = alarm
            keys[alarm.id] = alarm.key
        next_id = state.get("next_id")
        if not isinstance(next_id, int) or next_id <= max(keys, default=0):
            raise AlarmError(f"alarm snapshot next_id {next_id!r} is not above every alarm id")
        self._alarms, self._keys, self._next_id = alarms, keys, next_id

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> AlarmManager:
        """A new alarm list in the state :meth:`get_state` gave."""
        manager = cls()
        manager.set_state(state)
        return manager

    def _operated(self, alarm_id: int, operator: str) -> tuple[Alarm, str]:
        """The alarm an operator acts on, and the operator's name (which must not be empty)."""
        name = operator.strip()
        if not name:
            raise AlarmError("an operator action needs the operator's name; got an empty name")
        return self.get(alarm_id), name

    def _shelvable(self, alarm_id: int, operator: str) -> tuple[Alarm, str]:
        """Like :meth:`_operated`, for an alarm that may be shelved (neither shelved already
        nor out of service)."""
        alarm, name = self._operated(alarm_id, operator)
        if alarm.state is AlarmState.OUT_OF_SERVICE:
            raise AlarmError(f"{_label(alarm)} is out of service; return it to service first")
        if alarm.state is AlarmState.SHELVED:
            end = ("until it clears" if alarm.shelved_until_clear
                   else f"until {alarm.shelved_until:g} s")
            raise AlarmError(f"{_label(alarm)} is already shelved {end}")
        return alarm, name

    def _require(self, alarm_id: int, operator: str, state: AlarmState) -> tuple[Alarm, str]:
        """Like :meth:`_operated`, for an alarm that must be in ``state``."""
        alarm, name = self._operated(alarm_id, operator)
        if alarm.state is not state:
            raise AlarmError(f"{_label(alarm)} is not {state.value}: it is {alarm.state.value}")
        return alarm, name

    def _require_key(self, key: str) -> Alarm:
        alarm = self._alarms.get(key)
        if alarm is None:
            raise AlarmError(f"no alarm with key {key!r}")
        return alarm

    def _update(self, alarm: Alarm, time: float) -> None:
        """Store a changed record without a change of state."""
        if alarm != self._alarms[alarm.key]:
            self._alarms[alarm.key] = dataclasses.replace(alarm, updated_at=time)

    def _move(
        self, alarm: Alarm, state: AlarmState, *, time: float, reason: str,
        operator: str | None = None, shelved_until: float | None = None,
        shelved_until_clear: bool = False, wall_time: str | None = None, **changes: Any,
    ) -> Transitions:
        """Store ``alarm`` in ``state`` (a shelf's end only if given); return the transition."""
        moved = dataclasses.replace(
            alarm, state=state, updated_at=time, shelved_until=shelved_until,
            shelved_until_clear=shelved_until_clear, **changes
        )
        self._alarms[alarm.key] = moved
        return [AlarmTransition(alarm.id, alarm.key, time, alarm.state, state, reason, operator,
                                wall_time)]

    def _return(self, alarm: Alarm, time: float, reason: str, operator: str | None) -> Transitions:
        """Bring a hidden alarm back: unacknowledged if its condition is present, else normal."""
        state = AlarmState.UNACKNOWLEDGED if alarm.active else AlarmState.NORMAL
        fresh: dict[str, Any] = ({"acknowledged_by": None, "acknowledged_at": None,
                                  "acknowledged_wall_time": None} if alarm.active else {})
        return self._move(alarm, state, time=time, reason=reason, operator=operator, **fresh)
