"""Save and restore the whole supervisor, so a restart after ``kill -9`` resumes exactly.

:meth:`Supervisor.get_state <dpfdi.supervisor.scheduler.Supervisor.get_state>` and
``set_state`` call these; they read and write the scheduler's own fields.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np

from dpfdi.identify.model import IdentifiedModel
from dpfdi.state import pack, unpack
from dpfdi.supervisor.alarms import AlarmManager
from dpfdi.supervisor.monitor import Monitor
from dpfdi.supervisor.options import Phase

if TYPE_CHECKING:  # the scheduler imports this module
    from typing import Any as Supervisor

__all__ = ["restore_supervisor", "supervisor_state"]

#: Version of the checkpoint layout (2: the history packed; 1 is still read).
CHECKPOINT_VERSION = 2


def supervisor_state(supervisor: Supervisor) -> dict[str, Any]:
    """JSON-ready state of the supervisor, its tests and its alarm list."""
    s = supervisor
    return {
        "version": CHECKPOINT_VERSION,
        "phase": str(s.phase),
        "model": None if s.model is None else s.model.to_dict(),
        "substitutions": [list(pair) for pair in s.substitutions],
        "fault_device": s.fault_device,
        "fault_alarm": s.fault_alarm,
        "detected_at": s.detected_at,
        "refine_at": s.refine_at,
        "phase_since": s.phase_since,
        "last_time": s.last_time,
        "rejected": s.rejected,
        "communication_lost": s.communication_lost,
        "sequence": s.sequence,
        "started": s._started,
        "alarms": s.alarms.get_state(),
        "monitor": None if s.monitor is None else s.monitor.get_state(),
        "tracker": None if s.tracker is None else s.tracker.get_state(),
        "history": _packed_history(s.history),
    }


def _packed_history(history: deque[tuple[float, tuple[float, ...]]]) -> dict[str, Any]:
    """The recent samples, times in the first column, as :func:`~dpfdi.state.pack`."""
    if not history:
        return pack(np.zeros((0, 0)))
    return pack(np.column_stack([np.fromiter((t for t, _ in history), float, len(history)),
                                 np.array([values for _, values in history], dtype=float)]))


def _history(saved: Any) -> deque[tuple[float, tuple[float, ...]]]:
    if isinstance(saved, dict):  # version 2
        rows = unpack(saved).tolist()
        return deque((row[0], tuple(row[1:])) for row in rows)
    return deque(
        (float(t), tuple(math.nan if v is None else float(v) for v in values))
        for t, values in saved
    )


def restore_supervisor(supervisor: Supervisor, state: dict[str, Any]) -> None:
    """Bring a freshly built supervisor (same system and options) to a saved state."""
    s = supervisor
    if state.get("version") not in (1, CHECKPOINT_VERSION):
        raise ValueError(f"unknown checkpoint version {state.get('version')!r}")
    if state["model"] is not None:
        s.model = IdentifiedModel.from_dict(state["model"], source="checkpoint")
    s.system = s.base_system
    s.substitutions = []
    for device, spare in state["substitutions"]:
        s.system = s.system.substitute(device, spare)
        s.substitutions.append((device, spare))
    s.phase = Phase(state["phase"])
    s.fault_device = state["fault_device"]
    s.fault_alarm = state["fault_alarm"]
    s.detected_at = state["detected_at"]
    s.refine_at = state.get("refine_at")
    s.phase_since = float(state["phase_since"])
    s.last_time = state["last_time"]
    s.rejected = int(state["rejected"])
    s.communication_lost = bool(state["communication_lost"])
    s.sequence = int(state["sequence"])
    s._started = bool(state["started"])
    s.alarms = AlarmManager.from_state(state["alarms"])
    s.monitor = None
    if state["monitor"] is not None and s.model is not None:
        s.monitor = Monitor(s.model, s.system, s.settings, s.options.ranges)
        s.monitor.set_state(state["monitor"])
    s.tracker = None
    tracked = state.get("tracker")
    if tracked is not None and s.model is not None and s.options.tracking is not None:
        s.tracker = s._tracker(adapted=True)
        s.tracker.set_state(tracked)
    s.history = _history(state["history"])
    s.pending = []
