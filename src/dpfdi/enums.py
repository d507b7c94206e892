"""The statuses and kinds dpfdi reports, as string-valued enums.

Each member *is* its string (``Status.ISOLATED == "isolated"``), so JSON output, the
store and every comparison with a string are what they were; a result built with a
name outside its enum is refused at construction, naming the field. The scheduler's
``Phase`` and the alarms' ``AlarmState`` and ``Priority`` live with them
(:mod:`dpfdi.supervisor.scheduler`, :mod:`dpfdi.supervisor.alarms`).

>>> import json
>>> json.dumps({"status": Status.ISOLATED})
'{"status": "isolated"}'
>>> member(EventKind, "verdict", "Event.kind") is EventKind.VERDICT
True
>>> member(Status, "broken", "Diagnosis.status")  # doctest: +ELLIPSIS
Traceback (most recent call last):
dpfdi.errors.ParameterError: Diagnosis.status: 'broken' is not one of healthy, undecided, ...
"""

from __future__ import annotations

from enum import StrEnum
from typing import TypeVar

from dpfdi.errors import ParameterError

__all__ = ["EventKind", "EvidenceKind", "FaultKind", "Name", "Quality", "Status", "member"]


class Name(StrEnum):
    """A string-valued enum whose members print as their strings.

    >>> [Status.ISOLATED], f"{Status.ISOLATED}"
    (['isolated'], 'isolated')
    """

    def __repr__(self) -> str:
        return repr(self.value)


class Status(Name):
    """A verdict: a diagnosis's or an isolation decision's."""

    HEALTHY = "healthy"
    UNDECIDED = "undecided"
    ISOLATED = "isolated"
    AMBIGUOUS = "ambiguous"


class EventKind(Name):
    """What an event of the supervisor reports."""

    STATE = "state"
    EVIDENCE = "evidence"
    VERDICT = "verdict"
    ALARM = "alarm"
    WARNING = "warning"
    IDENTIFICATION = "identification"
    RECONFIGURATION = "reconfiguration"
    PROCESS_CHANGE = "process-change"
    FAULT_ESTIMATE = "fault-estimate"
    ACCESS = "access"  # a login, logout or failed login at the operator station


class EvidenceKind(Name):
    """Which test's alarm: a pair of groups, a pair of twins, a frozen or out-of-range
    reading."""

    PAIR = "pair"
    TWINS = "twins"
    FROZEN = "frozen"
    RANGE = "range"


class FaultKind(Name):
    """A sensor fault's type: eqs. (1)–(4) of the paper, and a frozen reading."""

    BIAS = "bias"
    DRIFT = "drift"
    PRECISION = "precision"
    GAIN = "gain"
    STUCK = "stuck"


class Quality(Name):
    """A validated signal's quality flag."""

    GOOD = "good"
    UNCERTAIN = "uncertain"
    BAD = "bad"


E = TypeVar("E", bound=StrEnum)


def member(enum: type[E], value: str, field: str) -> E:
    """``value`` as a member of ``enum``; ``field`` names it in the error.

    Raises
    ------
    ParameterError
        ``FIELD: 'value' is not one of ...``.
    """
    try:
        return enum(value)
    except ValueError:
        allowed = ", ".join(m.value for m in enum)
        raise ParameterError(f"{field}: {value!r} is not one of {allowed}") from None
