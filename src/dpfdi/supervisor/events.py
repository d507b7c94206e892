"""Events the supervisor emits: state transitions, evidence, verdicts, alarms, warnings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dpfdi.enums import EventKind, EvidenceKind, member

__all__ = ["KINDS", "Event", "Evidence"]

#: Every kind of event, as :class:`Event` describes them.
KINDS = tuple(kind.value for kind in EventKind)


@dataclass(frozen=True)
class Event:
    """Something that happened, with its reason.

    ``kind`` is one of ``state`` (a transition of the scheduler), ``evidence`` (a
    test alarmed), ``verdict``, ``alarm`` (an alarm changed state), ``warning``
    (bad data handled), ``identification`` (a model identified or adapted),
    ``reconfiguration``, ``process-change`` (the plant's parameters changed while every
    sensor agreed, or are back at the reference), ``fault-estimate``.
    ``sequence`` orders events of the same time and makes each one's key unique,
    so a replay after a crash writes no event twice.
    """

    time: float
    kind: str
    source: str
    message: str
    sensor: str | None = None
    data: dict[str, Any] = field(default_factory=dict)
    sequence: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.kind, EventKind):
            object.__setattr__(self, "kind", member(EventKind, self.kind, "Event.kind"))

    @property
    def key(self) -> str:
        """Deterministic identity of the event in the store."""
        return f"{self.source}/{self.sequence}/{self.kind}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation (for ``--json-events``)."""
        return {
            "time": self.time, "kind": self.kind, "source": self.source,
            "message": self.message, "sensor": self.sensor, "data": self.data,
        }


@dataclass(frozen=True)
class Evidence:
    """One test's first alarm: ``kind`` is ``pair``, ``twins``, ``frozen`` or ``range``."""

    kind: str
    key: str
    time: float
    test: str
    change_time: float

    def __post_init__(self) -> None:
        if not isinstance(self.kind, EvidenceKind):
            object.__setattr__(self, "kind", member(EvidenceKind, self.kind, "Evidence.kind"))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return dict(vars(self))
