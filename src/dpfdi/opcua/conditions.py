"""Alarms as OPC UA Alarms & Conditions (Part 9) of the publisher.

Each alarm of the supervisor is an instance of AlarmConditionType,
``Objects/dpfdi/Alarms/Alarm1`` (``ns=2;s=Alarm.1``), whose variables
(EnabledState, ActiveState, AckedState, Severity, Message, Retain, Comment,
ClientUserId, …) follow the alarm's state, and whose Acknowledge method
(``ns=2;s=Alarm.1.Acknowledge``, or the type's ``i=9111`` on the condition)
records the acknowledgment. Every change of the alarm is an event of the
condition's type, emitted by the Server object: ConditionId (the condition's
NodeId), SourceName (``T2.n``), ActiveState/Id, AckedState/Id, Severity from the
priority (:data:`SEVERITY`), Message. A condition that needs the operator (active
or unacknowledged) is retained, so ConditionRefresh (``i=3875`` on the Server
object) sends a client that subscribes late every standing condition.

An acknowledgment from any client — Acknowledge with the EventId of one of the
condition's events and a comment — is recorded by the publisher's
``acknowledge(alarm_id, operator, comment)`` with the calling session's user as
the operator, as ``dpfdi ack`` records it; an EventId the condition never sent is
BadEventIdUnknown, an alarm that cannot be acknowledged (already acknowledged,
normal) BadConditionBranchAlreadyAcked. AddComment (``ns=2;s=Alarm.1.AddComment``
or ``i=9029``) records the comment through ``comment(alarm_id, operator, text)``
and shows it on the condition; without that callback it is BadNotSupported.
Enable and Disable are BadNotSupported: taking an alarm out of service is an
engineer's action at the operator station, not any OPC UA client's.

Shelving: each condition has its ShelvingState, a ShelvedStateMachineType
(``ns=2;s=Alarm.1.ShelvingState``): CurrentState (Unshelved, TimedShelved or
OneShotShelved, its Id the state's NodeId), UnshelveTime (the milliseconds left, refreshed
at every commit), and the condition's MaxTimeShelved (12 h, as at the operator station).
TimedShelve(ShelvingTime, ms) on the ShelvingState (``ns=2;s=Alarm.1.ShelvingState.
TimedShelve`` or the type's ``i=2949``) records the shelf through ``shelve(alarm_id,
operator, seconds)`` as ``dpfdi shelve`` does, Unshelve (``i=2947``) through
``unshelve(alarm_id, operator)``; the alarm's shelf ends by the supervisor's clock and
the condition shows it again. A shelf hides the alarm from every station, so it needs a
named user, and, as at the operator station, an engineer: an anonymous session or an
operator's gets BadUserAccessDenied. A shelving time out of
(0, MaxTimeShelved] is BadShelvingTimeOutOfRange, a shelved alarm BadConditionAlreadyShelved,
Unshelve of one not shelved BadConditionNotShelved. OneShotShelve (``i=2948``, or
``ns=2;s=Alarm.1.ShelvingState.OneShotShelve``) records a one-shot shelf through
``shelve_until_clear(alarm_id, operator)`` as ``dpfdi shelve --until-clear`` does: the
alarm is OneShotShelved until its condition clears, when the supervisor ends the shelf, or
at the latest for MaxTimeShelved, which its UnshelveTime counts down; an alarm whose
condition is gone is BadInvalidState. Without that callback OneShotShelve is
BadNotSupported and its method not Executable.
"""

from __future__ import annotations

import contextvars
import logging
import math
import time as clock
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from typing import Any

from dpfdi.application.commands import LONGEST_SHELF
from dpfdi.errors import AccessDenied, DpfdiError
from dpfdi.supervisor.alarms import Alarm, AlarmState, Priority

__all__ = ["SEVERITY", "Conditions", "trace_operators"]

_log = logging.getLogger(__name__)

#: OPC UA Severity (1–1000) of each ISA-18.2 priority.
SEVERITY: Mapping[Priority, int] = {
    Priority.HIGH: 800, Priority.MEDIUM: 500, Priority.LOW: 300, Priority.DIAGNOSTIC: 100,
}

#: States in which the alarm waits for the operator's acknowledgment.
_UNACKNOWLEDGED = (AlarmState.UNACKNOWLEDGED, AlarmState.RETURNED_UNACKNOWLEDGED)

#: States in which the alarm is hidden from the operator.
_HIDDEN = (AlarmState.SHELVED, AlarmState.SUPPRESSED, AlarmState.OUT_OF_SERVICE)

#: The user of the session calling a method (set around each Call request).
_OPERATOR: contextvars.ContextVar[str | None] = contextvars.ContextVar("operator", default=None)

#: Whether that user is a named one (not an anonymous session).
_NAMED: contextvars.ContextVar[bool] = contextvars.ContextVar("named", default=False)

#: ShelvedStateMachineType: the methods (on the type, on AlarmConditionType's instance
#: declaration) and the states Unshelved, TimedShelved and OneShotShelved (their NodeIds).
_TIMED_SHELVE, _UNSHELVE, _ONE_SHOT_SHELVE = (2949, 9213), (2947, 9211), (2948, 9212)
_UNSHELVED, _TIMED_SHELVED, _ONE_SHOT_SHELVED = 2930, 2932, 2933

#: A callback that records an operator's action on an alarm and returns it as recorded.
Action = Callable[..., Alarm | None]


class Conditions:
    """The alarm conditions of one server.

    ``acknowledge(alarm_id, operator, comment)`` records an acknowledgment and
    returns the alarm as recorded; it raises :class:`~dpfdi.errors.DpfdiError` when
    the alarm cannot be acknowledged; ``comment``, ``shelve``, ``unshelve`` and
    ``shelve_until_clear`` record the other actions (each one missing: BadNotSupported).
    """

    def __init__(self, acknowledge: Callable[[int, str, str], Alarm | None],
                 comment: Callable[[int, str, str], Alarm | None] | None = None,
                 shelve: Callable[[int, str, float], Alarm | None] | None = None,
                 unshelve: Callable[[int, str], Alarm | None] | None = None,
                 shelve_until_clear: Callable[[int, str], Alarm | None] | None = None) -> None:
        self._acknowledge = acknowledge
        self._comment = comment
        self._shelve = shelve
        self._unshelve = unshelve
        self._shelve_until_clear = shelve_until_clear
        self._server: Any = None
        self._folder: Any = None
        self._index = 2
        self._sources: Mapping[str, Any] = {}
        self._generators: dict[int, Any] = {}
        self._alarm_of: dict[Any, int] = {}
        self._event_ids: dict[int, set[bytes]] = {}
        self._shown: dict[int, tuple[Any, ...]] = {}
        self.base = 0.0

    async def attach(self, server: Any, folder: Any, index: int,
                     sources: Mapping[str, Any]) -> None:
        """Serve the conditions in ``folder`` (before the server starts).

        ``sources`` maps a thruster's name to its object, the conditions' SourceNode.
        """
        from asyncua import ua

        self._server, self._folder, self._index, self._sources = server, folder, index, sources
        server.link_method(server.get_node(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge),
                           self._on_acknowledge)
        server.link_method(server.get_node(ua.ObjectIds.ConditionType_AddComment),
                           self._on_add_comment)
        for method in (ua.ObjectIds.ConditionType_Enable, ua.ObjectIds.ConditionType_Disable):
            server.link_method(server.get_node(method), _not_supported)
        for methods, callback in ((_TIMED_SHELVE, self._on_timed_shelve),
                                  (_UNSHELVE, self._on_unshelve),
                                  (_ONE_SHOT_SHELVE, self._on_one_shot_shelve)):
            for method in methods:
                server.link_method(server.get_node(ua.NodeId(method)), callback)

    async def publish(self, alarm: Alarm, epoch: float, comment: str = "",
                      operator: str | None = None) -> None:
        """Show ``alarm`` as it is now, if it changed; ``epoch``: the clock's base.

        ``comment`` and its ``operator`` (the acknowledging one if not given): a new
        comment, shown even if the alarm did not change.
        """
        from asyncua import ua

        self.base = epoch
        shown = _shown(alarm)
        shelved = alarm.state is AlarmState.SHELVED
        one_shot = shelved and alarm.shelved_until_clear
        shelving = ("OneShotShelved", _ONE_SHOT_SHELVED) if one_shot else (
            ("TimedShelved", _TIMED_SHELVED) if shelved else ("Unshelved", _UNSHELVED))
        if self._shown.get(alarm.id) == shown and not comment:
            if shelved and not one_shot:  # the time left
                await self._write_state(alarm.id, {
                    "ShelvingState/UnshelveTime": self._unshelve_time(alarm)})
            return
        self._shown[alarm.id] = shown
        generator = self._generators.get(alarm.id) or await self._add(alarm)
        event = generator.event
        acknowledged = alarm.state not in _UNACKNOWLEDGED
        severity = SEVERITY.get(alarm.priority, 500)
        source = self._sources.get(alarm.source)
        sensor = f".{alarm.sensor}" if alarm.sensor else ""
        fields: dict[str, Any] = {
            "SourceNode": source.nodeid if source is not None else ua.NodeId(ua.ObjectIds.Server),
            "SourceName": f"{alarm.source}{sensor}",
            "ConditionName": alarm.key,
            "ConditionClassName": ua.LocalizedText(alarm.kind),
            "Severity": severity,
            "LastSeverity": severity,
            "Message": ua.LocalizedText(alarm.message),
            "EnabledState": ua.LocalizedText("Enabled"), "EnabledState/Id": True,
            "ActiveState": ua.LocalizedText("Active" if alarm.active else "Inactive"),
            "ActiveState/Id": alarm.active,
            "AckedState": ua.LocalizedText("Acknowledged" if acknowledged
                                           else "Unacknowledged"),
            "AckedState/Id": acknowledged,
            "SuppressedOrShelved": alarm.state in _HIDDEN,
            "ShelvingState/CurrentState": ua.LocalizedText(shelving[0]),
            "ShelvingState/CurrentState/Id": ua.NodeId(shelving[1]),
            "ShelvingState/UnshelveTime": self._unshelve_time(alarm),
            "MaxTimeShelved": LONGEST_SHELF * 1000.0,
            "Retain": alarm.state is not AlarmState.NORMAL,
            "Comment": ua.LocalizedText(comment),
            "ClientUserId": operator or alarm.acknowledged_by or "",
            "Quality": ua.StatusCode(ua.StatusCodes.Good),
        }
        for name, value in fields.items():
            if name.startswith(("ShelvingState/", "MaxTimeShelved")):
                # not a field of the type's events, or one typed Duration (a NodeId)
                event.add_property(name, value, _variant_type(value))
            else:
                setattr(event, name, value)
        when = datetime.fromtimestamp(epoch + alarm.updated_at, UTC)
        await generator.trigger(time_attr=when)
        self._event_ids.setdefault(alarm.id, set()).add(bytes(event.EventId.Value))
        await self._write_state(alarm.id, {**fields, "Time": when, "EventId": event.EventId})

    async def _add(self, alarm: Alarm) -> Any:
        """The alarm's condition node and its event generator."""
        from asyncua import ua
        from asyncua.server.event_generator import EventGenerator

        node = await self._folder.add_object(
            ua.NodeId(f"Alarm.{alarm.id}", self._index), f"{self._index}:Alarm{alarm.id}",
            objecttype=ua.ObjectIds.AlarmConditionType, instantiate_optional=False)
        shelving = await node.add_object(
            ua.NodeId(f"Alarm.{alarm.id}.ShelvingState", self._index), "ShelvingState",
            objecttype=ua.ObjectIds.ShelvedStateMachineType, instantiate_optional=False)
        await node.add_property(ua.NodeId(f"Alarm.{alarm.id}.MaxTimeShelved", self._index),
                                "MaxTimeShelved", LONGEST_SHELF * 1000.0,
                                datatype=ua.NodeId(ua.ObjectIds.Duration))
        for method, callback in (("Acknowledge", self._on_acknowledge),
                                 ("AddComment", self._on_add_comment),
                                 ("Enable", _not_supported), ("Disable", _not_supported),
                                 ("ShelvingState.TimedShelve", self._on_timed_shelve),
                                 ("ShelvingState.Unshelve", self._on_unshelve),
                                 ("ShelvingState.OneShotShelve", self._on_one_shot_shelve)):
            self._server.link_method(self._server.get_node(
                ua.NodeId(f"Alarm.{alarm.id}.{method}", self._index)), callback)
        executable = self._shelve_until_clear is not None
        for attribute in (ua.AttributeIds.Executable, ua.AttributeIds.UserExecutable):
            await self._server.write_attribute_value(
                ua.NodeId(f"Alarm.{alarm.id}.ShelvingState.OneShotShelve", self._index),
                ua.DataValue(ua.Variant(executable, ua.VariantType.Boolean)), attribute)
        # One generator per condition: ConditionRefresh sends each condition's own last event.
        generator = EventGenerator(self._server.iserver.isession)
        await generator.init(ua.ObjectIds.AlarmConditionType, ua.ObjectIds.Server,
                             add_generates_event=not self._generators)
        generator.event.NodeId = node.nodeid
        self._generators[alarm.id] = generator
        self._alarm_of[node.nodeid] = self._alarm_of[shelving.nodeid] = alarm.id
        return generator

    def _unshelve_time(self, alarm: Alarm) -> float:
        """Milliseconds left of the alarm's shelf (0 when it is not shelved)."""
        if alarm.state is not AlarmState.SHELVED or alarm.shelved_until is None:
            return 0.0
        return max(0.0, (self.base + alarm.shelved_until - clock.time()) * 1000.0)

    async def _write_state(self, alarm_id: int, fields: Mapping[str, Any]) -> None:
        """Write the condition's variables (``ActiveState/Id``: ``Alarm.1.ActiveState.Id``)."""
        from asyncua import ua

        write = self._server.write_attribute_value
        for name, value in fields.items():
            node = ua.NodeId(f"Alarm.{alarm_id}.{name.replace('/', '.')}", self._index)
            variant = value if isinstance(value, ua.Variant) else ua.Variant(
                value, _variant_type(value))
            try:
                await write(node, ua.DataValue(variant))
            except Exception:  # a variable the condition does not have (none expected)
                _log.debug("condition %s has no %s", alarm_id, name)

    async def _on_acknowledge(self, parent: Any, event_id: Any, comment: Any) -> Any:
        return await self._operate(self._acknowledge, "acknowledgment", parent, event_id,
                                   comment)

    async def _on_add_comment(self, parent: Any, event_id: Any, comment: Any) -> Any:
        from asyncua import ua

        if self._comment is None:
            return ua.StatusCode(ua.StatusCodes.BadNotSupported)
        return await self._operate(self._comment, "comment", parent, event_id, comment)

    async def _on_timed_shelve(self, parent: Any, shelving_time: Any) -> Any:
        from asyncua import ua

        milliseconds = shelving_time.Value if isinstance(shelving_time, ua.Variant) else (
            shelving_time)
        try:
            seconds = float(milliseconds) / 1000.0
        except (TypeError, ValueError):
            return ua.StatusCode(ua.StatusCodes.BadTypeMismatch)
        if not (math.isfinite(seconds) and 0 < seconds <= LONGEST_SHELF):
            return ua.StatusCode(ua.StatusCodes.BadShelvingTimeOutOfRange)
        return await self._shelving(self._shelve, parent, AlarmState.SHELVED,
                                    ua.StatusCodes.BadConditionAlreadyShelved, seconds)

    async def _on_one_shot_shelve(self, parent: Any) -> Any:
        from asyncua import ua

        return await self._shelving(self._shelve_until_clear, parent, AlarmState.SHELVED,
                                    ua.StatusCodes.BadConditionAlreadyShelved)

    async def _on_unshelve(self, parent: Any) -> Any:
        from asyncua import ua

        return await self._shelving(self._unshelve, parent, None,
                                    ua.StatusCodes.BadConditionNotShelved)

    async def _shelving(self, action: Action | None, parent: Any, refused: AlarmState | None,
                        problem: int, *arguments: Any) -> Any:
        """A client's TimedShelve, OneShotShelve or Unshelve on the ShelvingState ``parent``.

        ``refused``: the state in which the action is ``problem`` (``None``: any other
        than shelved).
        """
        from asyncua import ua

        alarm_id = self._alarm_of.get(parent)
        if action is None:
            return ua.StatusCode(ua.StatusCodes.BadNotSupported)
        if alarm_id is None:
            return ua.StatusCode(ua.StatusCodes.BadNodeIdInvalid)
        if not _NAMED.get():
            return ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
        state = self._shown[alarm_id][0]
        if state is refused or (refused is None and state is not AlarmState.SHELVED):
            return ua.StatusCode(problem)
        operator = _OPERATOR.get() or "OPC UA client"
        try:
            alarm = action(alarm_id, operator, *arguments)
        except AccessDenied as error:
            _log.info("shelving of alarm %s refused: %s", alarm_id, error)
            return ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
        except DpfdiError as error:
            _log.info("shelving of alarm %s refused: %s", alarm_id, error)
            return ua.StatusCode(ua.StatusCodes.BadInvalidState)
        if alarm is not None:
            await self.publish(alarm, self.base)
        return []

    async def _operate(self, action: Callable[[int, str, str], Alarm | None], name: str,
                       parent: Any, event_id: Any, comment: Any) -> Any:
        """A client's Acknowledge or AddComment on the condition ``parent``."""
        from asyncua import ua

        alarm_id = self._alarm_of.get(parent)
        if alarm_id is None:
            return ua.StatusCode(ua.StatusCodes.BadNodeIdInvalid)
        identifier = event_id.Value if isinstance(event_id, ua.Variant) else event_id
        if bytes(identifier or b"") not in self._event_ids.get(alarm_id, set()):
            return ua.StatusCode(ua.StatusCodes.BadEventIdUnknown)
        text = comment.Value if isinstance(comment, ua.Variant) else comment
        note = str(getattr(text, "Text", text) or "")
        operator = _OPERATOR.get() or "OPC UA client"
        try:
            alarm = action(alarm_id, operator, note)
        except DpfdiError as error:
            _log.info("%s of alarm %s refused: %s", name, alarm_id, error)
            return ua.StatusCode(ua.StatusCodes.BadConditionBranchAlreadyAcked
                                 if name == "acknowledgment" else ua.StatusCodes.BadInvalidState)
        if alarm is not None:
            await self.publish(alarm, self.base, note, operator)
        return []


async def _not_supported(parent: Any, *arguments: Any) -> Any:
    from asyncua import ua

    return ua.StatusCode(ua.StatusCodes.BadNotSupported)


def _shown(alarm: Alarm) -> tuple[Any, ...]:
    """What an event shows of an alarm; a change is a new event."""
    return (alarm.state, alarm.active, alarm.message, alarm.priority, alarm.acknowledged_by,
            alarm.shelved_until, alarm.shelved_until_clear)


def _variant_type(value: Any) -> Any:
    """The OPC UA type of a condition's field."""
    from asyncua import ua

    types = {bool: ua.VariantType.Boolean, str: ua.VariantType.String,
             int: ua.VariantType.UInt16, float: ua.VariantType.Double,
             datetime: ua.VariantType.DateTime, ua.LocalizedText: ua.VariantType.LocalizedText,
             ua.StatusCode: ua.VariantType.StatusCode, ua.NodeId: ua.VariantType.NodeId}
    return types[type(value)]


def trace_operators(server: Any) -> None:
    """Tell method callbacks the calling session's user."""
    iserver = server.iserver
    create = iserver.create_session

    def create_session(name: str, *args: Any, **kwargs: Any) -> Any:
        session = create(name, *args, **kwargs)
        call = session.call

        async def traced(parameters: Any) -> Any:
            name = getattr(getattr(session, "user", None), "name", None)
            token = _OPERATOR.set(name or f"anonymous OPC UA session {session.name}")
            named = _NAMED.set(bool(name))
            try:
                return await call(parameters)
            finally:
                _NAMED.reset(named)
                _OPERATOR.reset(token)

        session.call = traced
        return session

    iserver.create_session = create_session
