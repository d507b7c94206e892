"""The operator's acknowledgment from the command line, applied to the store at once.

The alarm's row, its transition and an event are written now, so ``dpfdi
alarms`` shows the acknowledgment; the supervisor — running now or resumed later
— reads the same command from the store's queue and reacts (a sensor fault
acknowledged after repair sends it back to the safe-condition check).
"""

from __future__ import annotations

import time as clock
from pathlib import Path

from dpfdi.store.sqlite import Store
from dpfdi.supervisor.alarms import AlarmError, AlarmManager
from dpfdi.supervisor.runner import COMMANDS_KEY

__all__ = ["acknowledge"]


def acknowledge(db: Path, alarm_id: int, operator: str, comment: str = "") -> str:
    """Acknowledge alarm ``alarm_id`` in the store ``db``; the confirmation message."""
    with Store(db) as store, store.transaction():
        alarm = store.alarm(alarm_id)
        if alarm is None:
            known = ", ".join(str(a.id) for a in store.alarms()) or "none"
            raise AlarmError(f"{db}: no alarm {alarm_id} (alarms: {known})")
        manager = AlarmManager.restore(_snapshot(store))
        now = clock.time()
        at = max(alarm.updated_at, alarm.raised_at or 0.0)
        transitions = manager.acknowledge(alarm_id, operator=operator, time=at, comment=comment)
        queue = store.load_state(COMMANDS_KEY, []) or []
        command = {"alarm_id": alarm_id, "operator": operator, "comment": comment, "at": now}
        store.save_state(COMMANDS_KEY, [*queue, command])
        store.save_alarm(manager.get(alarm_id))
        key = f"ack/{alarm_id}/{len(store.transitions(alarm_id))}"
        for transition in transitions:
            store.record_transition(transition, dedupe_key=key)
        store.append_event(
            at, "alarm", alarm.source, f"{operator} acknowledged alarm {alarm_id}",
            sensor=alarm.sensor, data={"operator": operator, "comment": comment},
            dedupe_key=key,
        )
    return f"alarm {alarm_id} acknowledged by {operator}: {alarm.message}"


def _snapshot(store: Store) -> dict[str, object]:
    alarms = store.alarms()
    return {
        "version": 1,
        "next_id": max((a.id for a in alarms), default=0) + 1,
        "alarms": [a.to_dict() for a in alarms],
    }
