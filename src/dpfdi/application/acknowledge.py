"""The operator's acknowledgment from the command line, applied to the store at once.

The alarm's row, its transition and an event are written now, with the stream's time
as the store last saw it and the UTC wall-clock time of the action, so ``dpfdi
alarms`` shows the acknowledgment; the supervisor — running now or resumed later
— reads the same command from the store's queue and reacts (a sensor fault
acknowledged after repair sends it back to the safe-condition check).
"""

from __future__ import annotations

from pathlib import Path

from dpfdi.application.commands import record_action
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.alarms import AlarmError

__all__ = ["acknowledge"]


def acknowledge(db: Path, alarm_id: int, operator: str, comment: str = "") -> str:
    """Acknowledge alarm ``alarm_id`` in the store ``db``; the confirmation message."""
    with Store(db) as store:
        alarm = store.alarm(alarm_id)
        if alarm is None:
            known = ", ".join(str(a.id) for a in store.alarms()) or "none"
            raise AlarmError(f"{db}: no alarm {alarm_id} (alarms: {known})")
        transitions = record_action(store, "acknowledge", [alarm_id], operator, comment=comment)
    when = transitions[0].wall_time if transitions else None
    return (f"alarm {alarm_id} acknowledged by {operator}"
            f"{f' at {when}' if when else ''}: {alarm.message}")
