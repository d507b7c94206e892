"""Supervision of a running vessel: the ISA-18.2 alarm list."""

from __future__ import annotations

from dpfdi.supervisor.alarms import (
    Alarm,
    AlarmError,
    AlarmManager,
    AlarmState,
    AlarmTransition,
    Priority,
)

__all__ = ["Alarm", "AlarmError", "AlarmManager", "AlarmState", "AlarmTransition", "Priority"]
