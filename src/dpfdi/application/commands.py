"""Operator actions on alarms: written to the store at once, applied by the supervisor.

An action — acknowledge, shelve (for a time, or until the condition clears), unshelve,
remove from service, return to service — is
written to the store in one transaction: the alarm's row, its transition, an event naming
the operator (with the comment, the role and the wall-clock time) and a command in the
store's queue. ``dpfdi alarms`` and every open operator page see it at once; the
supervisor, running now or resumed later, reads the queue when it commits and applies the
same action to its own alarm list (:func:`apply_command`), so its next write agrees with
the store. Several alarms are acted on together or not at all.

A shelf lasts ``duration`` seconds of the supervisor's clock (the stream's time, the wall
clock for a live source at real time); the supervisor returns expired shelves at each
commit (:func:`expire_shelves`). With no supervisor running, the stream's clock has
stopped, and :func:`expire_idle_shelves` ends shelves by the wall clock instead. A shelf
lasts at most :data:`LONGEST_SHELF`: a shelved alarm must come back within a watch. A
one-shot shelf (``shelve-until-clear``) has no end time: the supervisor ends it when the
alarm's condition clears.

A comment — on its own (:func:`record_comment`) or with an action — is kept in the
store's comments of the alarm and in the journal.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time as clock
from collections.abc import Sequence
from typing import Any

from dpfdi.store.sqlite import CommentRecord, Store, utc_now
from dpfdi.supervisor.alarms import (
    LONGEST_SHELF,
    AlarmError,
    AlarmManager,
    AlarmState,
    AlarmTransition,
)

__all__ = [
    "ACTIONS", "COMMANDS_KEY", "IDLE_SHELVES_KEY", "LONGEST_SHELF", "apply_command",
    "expire_idle_shelves", "expire_shelves", "record_action", "record_comment", "store_time",
    "supervisor_running",
]

#: The store's queue of operator commands (read by :mod:`dpfdi.application.runner`).
COMMANDS_KEY = "commands"

#: Checkpoint key of the supervisor, whose save time is the stream's clock.
CHECKPOINT_KEY = "supervisor"

#: Wall-clock ends of shelves made while no supervisor runs: ``{alarm id: epoch seconds}``.
IDLE_SHELVES_KEY = "idle-shelves"

#: Key of the running supervisor's process id (written by :mod:`dpfdi.application.runner`).
RUNNER_KEY = "runner"


#: Operator actions and what each needs: (a shelf duration, the engineer role).
ACTIONS: dict[str, tuple[bool, bool]] = {
    "acknowledge": (False, False),
    "shelve": (True, True),
    "shelve-until-clear": (False, True),
    "unshelve": (False, True),
    "remove-from-service": (False, True),
    "return-to-service": (False, True),
}


def _apply(
    manager: AlarmManager, action: str, alarm_id: int, operator: str, time: float,
    comment: str, duration: float | None, wall_time: str | None = None,
) -> list[AlarmTransition]:
    """One action on ``manager``; the transitions it caused."""
    if action == "acknowledge":
        return manager.acknowledge(alarm_id, operator=operator, time=time, comment=comment,
                                   wall_time=wall_time)
    if action == "shelve":
        if duration is None or not (math.isfinite(duration) and 0 < duration <= LONGEST_SHELF):
            raise AlarmError(f"alarm {alarm_id}: a shelf lasts more than 0 and at most "
                             f"{LONGEST_SHELF:g} s, got {duration!r}")
        return manager.shelve(alarm_id, operator=operator, time=time, until=time + duration)
    if action == "shelve-until-clear":
        return manager.shelve_until_clear(alarm_id, operator=operator, time=time)
    if action == "unshelve":
        return manager.unshelve(alarm_id, operator=operator, time=time)
    if action == "remove-from-service":
        return manager.remove_from_service(alarm_id, operator=operator, time=time)
    if action == "return-to-service":
        return manager.return_to_service(alarm_id, operator=operator, time=time)
    raise AlarmError(f"unknown alarm action {action!r}; expected one of {', '.join(ACTIONS)}")


def store_time(store: Store) -> float:
    """The supervisor's clock as the store last saw it [s].

    The time of the last checkpoint, or of the latest alarm change if there is none.
    """
    saved = store.state_time(CHECKPOINT_KEY)
    times = [t for a in store.alarms() for t in (a.updated_at, a.raised_at) if t is not None]
    return max([*times, *([saved] if saved is not None else [])], default=0.0)


def record_action(
    store: Store, action: str, alarm_ids: Sequence[int], operator: str, *, comment: str = "",
    duration: float | None = None, role: str | None = None, live: bool = True,
    time: float | None = None,
) -> list[AlarmTransition]:
    """Apply ``action`` to every alarm of ``alarm_ids`` in the store, all or none.

    ``live``: a supervisor is running and will expire the shelves; if not, a shelf's
    wall-clock end is kept for :func:`expire_idle_shelves`. ``time``: the supervisor's
    clock, the store's (:func:`store_time`) if not given. Raises :class:`AlarmError`
    (nothing written) when an alarm is unknown or its state does not allow the action.
    """
    if action not in ACTIONS:
        raise AlarmError(f"unknown alarm action {action!r}; expected one of {', '.join(ACTIONS)}")
    if not alarm_ids:
        raise AlarmError(f"{action}: no alarm selected")
    wall = utc_now()
    transitions: list[AlarmTransition] = []
    with store.transaction():
        alarms = {a.id: a for a in store.alarms()}
        unknown = [i for i in alarm_ids if i not in alarms]
        if unknown:
            known = ", ".join(str(i) for i in alarms) or "none"
            raise AlarmError(f"no alarm {', '.join(map(str, unknown))} (alarms: {known})")
        manager = AlarmManager.from_state(snapshot(store))
        now = store_time(store) if time is None else time
        queue = list(store.load_state(COMMANDS_KEY, []) or [])
        idle = dict(store.load_state(IDLE_SHELVES_KEY, {}) or {})
        for alarm_id in dict.fromkeys(alarm_ids):
            alarm = alarms[alarm_id]
            changed = _apply(manager, action, alarm_id, operator, now, comment, duration, wall)
            # the operator's reason goes into the alarm's history (an acknowledgment's
            # comment is its reason already)
            noted = action != "acknowledge" and comment.strip()
            changed = [dataclasses.replace(t, wall_time=wall,
                                           reason=f"{t.reason}: {comment.strip()}" if noted
                                           else t.reason) for t in changed]
            transitions += changed
            queue.append({"action": action, "alarm_id": alarm_id, "operator": operator,
                          "comment": comment, "duration": duration, "at": clock.time(),
                          "time": now, "wall_time": wall})
            if action == "shelve" and not live and duration is not None:
                idle[str(alarm_id)] = clock.time() + duration
            elif action == "shelve-until-clear" and not live:  # ends at the longest shelf
                idle[str(alarm_id)] = clock.time() + LONGEST_SHELF
            elif action == "unshelve":
                idle.pop(str(alarm_id), None)
            store.save_alarm(manager.get(alarm_id))
            key = f"{action}/{alarm_id}/{len(store.transitions(alarm_id))}"
            for transition in changed:
                store.record_transition(transition, dedupe_key=key)
            if comment.strip():
                store.record_comment(alarm_id, now, operator, comment.strip(), action=action,
                                     wall_time=wall, dedupe_key=key)
            store.append_event(
                now, "alarm", alarm.source, f"{operator} {_done(action, alarm_id)}",
                sensor=alarm.sensor, dedupe_key=key, wall_time=wall,
                data={"operator": operator, "role": role, "comment": comment, "action": action,
                      "duration": duration, "wall_time": wall,
                      **({"transition": changed[0].to_dict()} if changed else {})},
            )
        store.save_state(COMMANDS_KEY, queue)
        store.save_state(IDLE_SHELVES_KEY, idle)
    return transitions


def record_comment(
    store: Store, alarm_id: int, operator: str, text: str, *, time: float | None = None,
) -> CommentRecord:
    """Keep an operator's comment on alarm ``alarm_id``, with a journal event.

    ``time``: the stream's, the store's clock (:func:`store_time`) if not given. Raises
    :class:`AlarmError` (nothing written) for an unknown alarm, an empty comment or name.
    """
    name, note = operator.strip(), text.strip()
    if not name:
        raise AlarmError("a comment needs the operator's name; got an empty name")
    if not note:
        raise AlarmError(f"alarm {alarm_id}: the comment is empty")
    wall = utc_now()
    with store.transaction():
        alarm = store.alarm(alarm_id)
        if alarm is None:
            known = ", ".join(str(a.id) for a in store.alarms()) or "none"
            raise AlarmError(f"no alarm {alarm_id} (alarms: {known})")
        now = store_time(store) if time is None else time
        key = f"comment/{alarm_id}/{len(store.comments(alarm_id))}"
        store.record_comment(alarm_id, now, name, note, wall_time=wall, dedupe_key=key)
        store.append_event(now, "alarm", alarm.source, f"{name} commented alarm {alarm_id}: {note}",
                           sensor=alarm.sensor, dedupe_key=key, wall_time=wall,
                           data={"action": "comment", "alarm_id": alarm_id, "operator": name,
                                 "comment": note, "wall_time": wall})
        return store.comments(alarm_id)[-1]


def supervisor_running(store: Store) -> bool:
    """Whether a supervisor of another process runs on the store (its process is alive)."""
    pid = (store.load_state(RUNNER_KEY) or {}).get("pid")
    if not isinstance(pid, int) or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def expire_idle_shelves(store: Store, wall_now: float | None = None) -> list[AlarmTransition]:
    """End, by the wall clock, the shelves made while no supervisor runs.

    The shelve command leaves the queue with its end, so a supervisor resumed later
    does not shelve the alarm again.
    """
    wall_now = clock.time() if wall_now is None else wall_now
    idle = store.load_state(IDLE_SHELVES_KEY, {}) or {}
    if not any(float(end) <= wall_now for end in idle.values()):
        return []
    transitions: list[AlarmTransition] = []
    with store.transaction():
        idle = dict(store.load_state(IDLE_SHELVES_KEY, {}) or {})
        due = {int(i) for i, end in idle.items() if float(end) <= wall_now}
        manager = AlarmManager.from_state(snapshot(store))
        for alarm_id in sorted(due):
            idle.pop(str(alarm_id), None)
            alarm = store.alarm(alarm_id)
            if alarm is None or alarm.state is not AlarmState.SHELVED:
                continue
            changed = manager.tick(float(alarm.shelved_until or 0.0))
            changed = [t for t in changed if t.alarm_id == alarm_id]
            store.save_alarm(manager.get(alarm_id))
            key = f"shelf-expiry/{alarm_id}/{len(store.transitions(alarm_id))}"
            for transition in changed:
                store.record_transition(transition, dedupe_key=key)
                store.append_event(transition.time, "alarm", alarm.source, transition.reason,
                                   sensor=alarm.sensor, dedupe_key=key,
                                   data={"transition": transition.to_dict()})
            transitions += changed
        queue = [c for c in store.load_state(COMMANDS_KEY, []) or []
                 if not (c.get("action") == "shelve" and int(c["alarm_id"]) in due)]
        store.save_state(COMMANDS_KEY, queue)
        store.save_state(IDLE_SHELVES_KEY, idle)
    return transitions


def apply_command(supervisor: Any, command: dict[str, Any], time: float) -> None:
    """Apply one queued command to a running supervisor (or fleet), silently.

    The command's transition and event are in the store already (written by
    :func:`record_action` or ``dpfdi ack``); an acknowledgment also tells the
    scheduler that the repair is done.
    """
    action = str(command.get("action", "acknowledge"))
    alarm_id = int(command["alarm_id"])
    operator = str(command["operator"])
    if action == "acknowledge":
        supervisor.acknowledge(alarm_id, operator=operator, time=time,
                               comment=str(command.get("comment", "")), recorded=True)
        if command.get("wall_time") is not None:  # when the operator acted, not now
            supervisor.alarms.stamp_acknowledgment(
                alarm_id, time=float(command.get("time", time)),
                wall_time=str(command["wall_time"]))
        return
    duration = command.get("duration")
    _apply(supervisor.alarms, action, alarm_id, operator, time, "",
           None if duration is None else float(duration))


def expire_shelves(supervisor: Any, time: float) -> None:
    """Return the shelves of a running supervisor that ended by ``time``, as events."""
    for transition in supervisor.alarms.tick(time):
        alarm = supervisor.alarms.get(transition.alarm_id)
        owner = getattr(supervisor, "supervisors", {}).get(alarm.source, supervisor)
        owner.emit(time, "alarm", transition.reason, sensor=alarm.sensor,
                   transition=transition.to_dict())


def snapshot(store: Store) -> dict[str, Any]:
    """The store's alarms as an :class:`AlarmManager` snapshot."""
    alarms = store.alarms()
    return {"version": 1, "next_id": max((a.id for a in alarms), default=0) + 1,
            "alarms": [a.to_dict() for a in alarms]}


def _done(action: str, alarm_id: int) -> str:
    """What the operator did, as the journal says it: ``shelved alarm 3 until it clears``."""
    if action == "shelve-until-clear":
        return f"shelved alarm {alarm_id} until it clears"
    return {"acknowledge": "acknowledged", "shelve": "shelved", "unshelve": "unshelved",
            "remove-from-service": "removed from service",
            "return-to-service": "returned to service"}[action] + f" alarm {alarm_id}"
