"""ISA-18.2 alarm records: states, priorities, an alarm and a change of its state.

The records are frozen dataclasses that convert to and from JSON-ready dictionaries, the
form in which the store and the checkpoint keep them; a field added later has a default, so
a record written before it still loads. :mod:`dpfdi.supervisor.alarms` manages them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, ClassVar, Self

from dpfdi.errors import AlarmError

__all__ = ["STANDING_STATES", "Alarm", "AlarmState", "AlarmTransition", "Priority"]


class AlarmState(StrEnum):
    """ISA-18.2 alarm state.

    ``SHELVED`` is the operator's temporary hiding of a nuisance alarm; ``SUPPRESSED`` is
    suppression by design (the source is stopped, or a higher alarm explains this one);
    ``OUT_OF_SERVICE`` is removal for maintenance.
    """

    NORMAL = "normal"
    UNACKNOWLEDGED = "active-unacknowledged"
    ACKNOWLEDGED = "active-acknowledged"
    RETURNED_UNACKNOWLEDGED = "returned-unacknowledged"
    SHELVED = "shelved"
    SUPPRESSED = "suppressed"
    OUT_OF_SERVICE = "out-of-service"


#: States in which the alarm needs the operator's attention.
STANDING_STATES = frozenset(
    {AlarmState.UNACKNOWLEDGED, AlarmState.ACKNOWLEDGED, AlarmState.RETURNED_UNACKNOWLEDGED}
)


class Priority(StrEnum):
    """ISA-18.2 alarm priority.

    The target distribution of annunciated alarms is about 5 % high, 15 %
    medium and 80 % low. Diagnostic alarms report the health of the
    instrumentation itself and are not counted in that distribution.
    """

    HIGH = "high"
    MEDIUM = "medium"
    LOW = "low"
    DIAGNOSTIC = "diagnostic"


_ENUM_FIELDS: dict[str, type[StrEnum]] = {
    "priority": Priority, "state": AlarmState, "from_state": AlarmState, "to_state": AlarmState
}


def enum_member(enum: type[StrEnum], value: Any, what: str) -> Any:
    """The member of ``enum`` with this value; :class:`AlarmError` naming ``what`` if none."""
    try:
        return enum(value)
    except ValueError:
        allowed = ", ".join(member.value for member in enum)
        raise AlarmError(f"{what} {value!r} is not one of {allowed}") from None


class _Record:
    """Conversion of a frozen record dataclass to and from a JSON-ready dictionary."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary, enums as their values."""
        return {
            name: value.value if isinstance(value, StrEnum) else value
            for name, value in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> Self:
        """Record from a dictionary written by :meth:`to_dict`."""
        fields = dataclasses.fields(cls)
        names = [field.name for field in fields if field.name in record
                 or field.default is dataclasses.MISSING]
        missing = [name for name in names if name not in record]
        if missing:
            raise AlarmError(f"{cls.__name__} record lacks the field(s) {', '.join(missing)}")
        values = {name: record[name] for name in names}
        for name, enum in _ENUM_FIELDS.items():
            if name in values:
                values[name] = enum_member(enum, values[name], f"{cls.__name__} record: {name}")
        return cls(**values)


@dataclass(frozen=True)
class Alarm(_Record):
    """One alarm tag and its current ISA-18.2 state.

    ``active`` says whether the condition is present now, in every state.
    ``raised_at`` is when the condition last appeared; ``acknowledged_by`` and
    ``acknowledged_at`` the last acknowledgement (stream time, and
    ``acknowledged_wall_time`` the UTC wall clock when the operator acted, ISO 8601);
    ``shelved_until`` the end of the shelf while the alarm is shelved, and
    ``shelved_until_clear`` whether the shelf is instead one-shot (it ends when the
    condition clears).

    Examples
    --------
    >>> alarm = Alarm(1, "T1/ia_r/sensor-fault", "T1", "ia_r", "sensor-fault", Priority.HIGH,
    ...               AlarmState.UNACKNOWLEDGED, True, "ia_r disagrees with its twin",
    ...               12.0, None, None, None, 12.0)
    >>> alarm.to_dict()["state"]
    'active-unacknowledged'
    >>> Alarm.from_dict(alarm.to_dict()) == alarm
    True
    """

    id: int
    key: str
    source: str
    sensor: str | None
    kind: str
    priority: Priority
    state: AlarmState
    active: bool
    message: str
    raised_at: float | None
    acknowledged_by: str | None
    acknowledged_at: float | None
    shelved_until: float | None
    updated_at: float
    acknowledged_wall_time: str | None = None
    shelved_until_clear: bool = False


@dataclass(frozen=True)
class AlarmTransition(_Record):
    """A change of an alarm's state, with why and by whom (``None``: the system).

    ``time`` is the stream's clock; ``wall_time`` the UTC wall clock (ISO 8601) of an
    operator's action, or ``None`` until the store records it (at the present time).
    """

    alarm_id: int
    key: str
    time: float
    from_state: AlarmState
    to_state: AlarmState
    reason: str
    operator: str | None
    wall_time: str | None = None
