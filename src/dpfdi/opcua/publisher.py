"""dpfdi's OPC UA server: validated signals, state and alarms.

Address space (namespace ``urn:dpfdi:supervisor:signals``, index 2), per source
(thruster) ``T1``::

    Objects/dpfdi/T1/Validated/shaft_speed   ns=2;s=T1.shaft_speed   Double, StatusCode
    Objects/dpfdi/T1/Validated/shaft_speed.Origin (property)          "n+n_r", "model", …
    Objects/dpfdi/T1/State                   ns=2;s=T1.State         "supervising", …
    Objects/dpfdi/T1/RuleMatrix              ns=2;s=T1.RuleMatrix    Int32[groups][groups]
    Objects/dpfdi/T1/Groups                  ns=2;s=T1.Groups        String[]
    Objects/dpfdi/T1/IsolatedFault/{Sensor, Type, Size, Description}   (Size: the bias,
                                             drift rate, sigma or gain factor, in the sensor's unit)
    Objects/dpfdi/Alarms/Alarm1              ns=2;s=Alarm.1          the alarm's condition

A validated value carries the reading's SourceTimestamp and the StatusCode of
its quality: Good (two or more healthy instruments), Uncertain (one, a fault
pending, or the virtual sensor: ``UncertainSubstituteValue``), Bad (no value).
Each alarm is an AlarmConditionType condition (OPC UA Part 9) whose events —
on every change of state, emitted by the Server object — carry ActiveState,
AckedState, Severity (from the priority), Message and the ConditionId.
Acknowledge (method ``i=9111`` on the condition) from any client records the
acknowledgment in the store with the session's user and the comment, exactly as
``dpfdi ack`` does, and the running supervisor applies it at its next commit.
"""

from __future__ import annotations

import contextvars
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from dpfdi.errors import DpfdiError
from dpfdi.supervisor.alarms import Alarm, AlarmState, Priority
from dpfdi.supervisor.events import Event

__all__ = ["NAMESPACE", "SEVERITY", "Publisher"]

_log = logging.getLogger(__name__)

#: Namespace URI of the published nodes.
NAMESPACE = "urn:dpfdi:supervisor:signals"

#: OPC UA Severity (1–1000) of each ISA-18.2 priority.
SEVERITY: Mapping[Priority, int] = {
    Priority.HIGH: 800, Priority.MEDIUM: 500, Priority.LOW: 300, Priority.DIAGNOSTIC: 100,
}

#: The user of the session calling a method (set around each Call request).
_OPERATOR: contextvars.ContextVar[str | None] = contextvars.ContextVar("operator", default=None)


class Publisher:
    """The OPC UA server of the supervisor's results.

    ``acknowledge(alarm_id, operator, comment)`` records an acknowledgment (the
    store's, as ``dpfdi ack``) and returns the alarm as recorded; it raises
    :class:`~dpfdi.errors.DpfdiError` when the alarm cannot be acknowledged. ``base``
    is the supervisor's clock origin (seconds since the epoch) for events' times.
    """

    def __init__(
        self,
        endpoint: str,
        sources: Mapping[str, Sequence[str]],
        groups: Sequence[str],
        acknowledge: Callable[[int, str, str], Alarm | None],
        *,
        certificate: str | Path | None = None,
        private_key: str | Path | None = None,
        unencrypted: bool = False,
        users: dict[str, str] | None = None,
    ) -> None:
        self.endpoint = endpoint
        self.sources = {name: tuple(variables) for name, variables in sources.items()}
        self.groups = tuple(groups)
        self._acknowledge = acknowledge
        self._security = (certificate, private_key, unencrypted, users)
        self.url = endpoint
        self._server: Any = None
        self._index = 2
        self._values: dict[str, Any] = {}
        self._conditions: dict[int, Any] = {}
        self._alarm_of: dict[Any, int] = {}
        self._event_ids: dict[int, set[bytes]] = {}
        self._published: dict[int, tuple[Any, ...]] = {}
        self.base = 0.0
        self._generator: Any = None
        self._alarms_folder: Any = None
        self._source_nodes: dict[str, Any] = {}
        self._last_matrix: dict[str, Any] = {}
        self._last_text: dict[str, str] = {}

    async def start(self) -> str:
        """Start serving; return the URL (with the port chosen)."""
        from asyncua import Server, ua

        from dpfdi.opcua.security import PUBLISHER_URI, secure_server

        server = Server()
        await server.init()
        server.set_endpoint(self.endpoint)
        server.set_server_name("dpfdi supervisor")
        await server.set_application_uri(PUBLISHER_URI)
        certificate, private_key, unencrypted, users = self._security
        await secure_server(server, certificate=certificate, private_key=private_key,
                            unencrypted=unencrypted, users=users)
        _trace_operators(server)
        index = self._index = await server.register_namespace(NAMESPACE)
        root = await server.nodes.objects.add_object(ua.NodeId("dpfdi", index), f"{index}:dpfdi")
        for name, variables in self.sources.items():
            node = await root.add_object(ua.NodeId(name, index), f"{index}:{name}")
            self._source_nodes[name] = node
            folder = await node.add_folder(ua.NodeId(f"{name}.Validated", index),
                                           f"{index}:Validated")
            for variable in variables:
                key = f"{name}.{variable}"
                value = await folder.add_variable(
                    ua.NodeId(key, index), f"{index}:{variable}",
                    ua.Variant(math.nan, ua.VariantType.Double))
                await value.write_value(ua.DataValue(
                    ua.Variant(math.nan, ua.VariantType.Double),
                    StatusCode=ua.StatusCode(ua.StatusCodes.BadWaitingForInitialData)))
                self._values[key] = value.nodeid
                origin = await value.add_property(ua.NodeId(f"{key}.Origin", index), "Origin",
                                                  "none")
                self._values[f"{key}.Origin"] = origin.nodeid
            texts: tuple[tuple[str, Any], ...] = (("State", ""), ("Groups", list(self.groups)))
            for leaf, initial in texts:
                added = await node.add_variable(ua.NodeId(f"{name}.{leaf}", index),
                                                f"{index}:{leaf}", initial)
                self._values[f"{name}.{leaf}"] = added.nodeid
            size = len(self.groups)
            matrix = await node.add_variable(
                ua.NodeId(f"{name}.RuleMatrix", index), f"{index}:RuleMatrix",
                ua.Variant([[1] * size for _ in range(size)], ua.VariantType.Int32))
            self._values[f"{name}.RuleMatrix"] = matrix.nodeid
            fault = await node.add_object(ua.NodeId(f"{name}.IsolatedFault", index),
                                          f"{index}:IsolatedFault")
            leaves: tuple[tuple[str, Any], ...] = (
                ("Sensor", ""), ("Type", ""), ("Size", math.nan), ("Description", ""))
            for leaf, initial in leaves:
                added = await fault.add_variable(ua.NodeId(f"{name}.IsolatedFault.{leaf}", index),
                                                 f"{index}:{leaf}", initial)
                self._values[f"{name}.IsolatedFault.{leaf}"] = added.nodeid
        self._alarms_folder = await root.add_folder(ua.NodeId("Alarms", index), f"{index}:Alarms")
        self._generator = await server.get_event_generator(ua.ObjectIds.AlarmConditionType,
                                                           ua.ObjectIds.Server)
        server.link_method(server.get_node(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge),
                           self._on_acknowledge)
        await server.start()
        self._server = server
        bserver = server.bserver
        self.url = f"opc.tcp://{bserver.hostname}:{bserver.port}"
        return self.url

    async def stop(self) -> None:
        """Stop serving."""
        if self._server is not None:
            await self._server.stop()
            self._server = None

    # -- values ------------------------------------------------------------------------
    async def sample(self, stamp: float, supervisors: Mapping[str, Any]) -> None:
        """Publish validated signals, state and rule matrices.

        ``stamp`` is the sample's source time, seconds since the epoch.
        """
        from asyncua import ua

        if self._server is None:
            return
        when = datetime.fromtimestamp(stamp, UTC)
        write = self._server.write_attribute_value
        for name, supervisor in supervisors.items():
            for signal in supervisor.latest:
                key = f"{name}.{signal.variable}"
                node = self._values.get(key)
                if node is None:
                    continue
                status = _quality(signal.quality, signal.origin)
                await write(node, ua.DataValue(
                    ua.Variant(float(signal.value), ua.VariantType.Double),
                    StatusCode=ua.StatusCode(status), SourceTimestamp=when, ServerTimestamp=when))
                await self._text(f"{key}.Origin", signal.origin, when)
            await self._text(f"{name}.State", str(supervisor.phase), when)
            monitor = getattr(supervisor, "monitor", None)
            if monitor is not None:
                matrix = [[int(v) for v in row] for row in monitor.matrix().tolist()]
                if matrix != self._last_matrix.get(name):
                    self._last_matrix[name] = matrix
                    await write(self._values[f"{name}.RuleMatrix"], ua.DataValue(
                        ua.Variant(matrix, ua.VariantType.Int32), SourceTimestamp=when))

    async def _text(self, key: str, text: str, when: datetime) -> None:
        from asyncua import ua

        if self._last_text.get(key) == text:
            return
        self._last_text[key] = text
        await self._server.write_attribute_value(self._values[key], ua.DataValue(
            ua.Variant(text, ua.VariantType.String), SourceTimestamp=when))

    async def events(self, events: Sequence[Event], alarms: Sequence[Alarm], epoch: float) -> None:
        """Publish what events changed: faults and alarm conditions."""
        from asyncua import ua

        if self._server is None:
            return
        self.base = epoch
        for event in events:
            if event.kind not in ("verdict", "fault-estimate", "state") or (
                    event.source not in self.sources):
                continue
            when = datetime.fromtimestamp(epoch + event.time, UTC)
            prefix = f"{event.source}.IsolatedFault"
            if event.kind == "state" and event.data.get("state") in ("safe-check", "adapting"):
                values: dict[str, Any] = {"Sensor": "", "Type": "", "Size": math.nan,
                                          "Description": ""}
            elif event.kind == "state":
                continue
            else:
                values = {"Sensor": event.sensor or "",
                          "Type": str(event.data.get("fault_type") or ""),
                          "Size": _size(event.data.get("fault_parameters")),
                          "Description": event.message}
            for leaf, value in values.items():
                kind = ua.VariantType.Double if leaf == "Size" else ua.VariantType.String
                await self._server.write_attribute_value(
                    self._values[f"{prefix}.{leaf}"],
                    ua.DataValue(ua.Variant(value, kind), SourceTimestamp=when))
        for alarm in alarms:
            if self._published.get(alarm.id) != _shown(alarm):
                await self._condition(alarm, epoch)

    async def _condition(self, alarm: Alarm, epoch: float, comment: str = "") -> None:
        from asyncua import ua

        condition = self._conditions.get(alarm.id)
        if condition is None:
            condition = await self._alarms_folder.add_object(
                ua.NodeId(f"Alarm.{alarm.id}", self._index), f"{self._index}:Alarm{alarm.id}")
            self._conditions[alarm.id] = condition
            self._alarm_of[condition.nodeid] = alarm.id
        self._published[alarm.id] = _shown(alarm)
        event = self._generator.event
        source = self._source_nodes.get(alarm.source)
        event.SourceNode = source.nodeid if source is not None else ua.NodeId(ua.ObjectIds.Server)
        sensor = f".{alarm.sensor}" if alarm.sensor else ""
        event.SourceName = f"{alarm.source}{sensor}"
        event.NodeId = condition.nodeid
        event.ConditionName = alarm.key
        event.ConditionClassName = ua.LocalizedText(alarm.kind)
        severity = SEVERITY.get(alarm.priority, 500)
        event.Severity = severity
        event.LastSeverity = severity
        event.Message = ua.LocalizedText(alarm.message)
        acked = alarm.state not in (AlarmState.UNACKNOWLEDGED, AlarmState.RETURNED_UNACKNOWLEDGED)
        hidden = alarm.state in (AlarmState.SHELVED, AlarmState.SUPPRESSED,
                                 AlarmState.OUT_OF_SERVICE)
        fields = {
            "EnabledState": ua.LocalizedText("Enabled"), "EnabledState/Id": True,
            "ActiveState": ua.LocalizedText("Active" if alarm.active else "Inactive"),
            "ActiveState/Id": alarm.active,
            "AckedState": ua.LocalizedText("Acknowledged" if acked else "Unacknowledged"),
            "AckedState/Id": acked,
            "SuppressedState/Id": alarm.state is AlarmState.SUPPRESSED,
            "OutOfServiceState/Id": alarm.state is AlarmState.OUT_OF_SERVICE,
            "SuppressedOrShelved": hidden,
            "Retain": alarm.state is not AlarmState.NORMAL,
            "Comment": ua.LocalizedText(comment),
            "ClientUserId": alarm.acknowledged_by or "",
            "Quality": ua.StatusCode(ua.StatusCodes.Good),
        }
        for name, value in fields.items():
            setattr(event, name, value)
        when = datetime.fromtimestamp(epoch + alarm.updated_at, UTC)
        await self._generator.trigger(time_attr=when)
        self._event_ids.setdefault(alarm.id, set()).add(bytes(event.EventId.Value))

    async def _on_acknowledge(self, parent: Any, event_id: Any, comment: Any) -> Any:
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
            alarm = self._acknowledge(alarm_id, operator, note)
        except DpfdiError as error:
            _log.info("acknowledgment of alarm %s refused: %s", alarm_id, error)
            return ua.StatusCode(ua.StatusCodes.BadConditionBranchAlreadyAcked)
        if alarm is not None:
            await self._condition(alarm, self.base, note)
        return []


def _size(parameters: Any) -> float:
    """The fault's size: its first parameter's estimate.

    The bias, the drift rate, sigma or the gain factor.

    >>> _size({"size": {"value": 0.049, "low": 0.046, "high": 0.052}})
    0.049
    """
    if not isinstance(parameters, Mapping) or not parameters:
        return math.nan
    first = next(iter(parameters.values()))
    value: Any = first.get("value") if isinstance(first, Mapping) else first
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _shown(alarm: Alarm) -> tuple[Any, ...]:
    """What an event shows of an alarm; a change is a new event."""
    return (alarm.state, alarm.active, alarm.message, alarm.priority, alarm.acknowledged_by)


def _quality(quality: str, origin: str) -> int:
    from asyncua import ua

    if quality == "good":
        return int(ua.StatusCodes.Good)
    if quality == "uncertain":
        return int(ua.StatusCodes.UncertainSubstituteValue if origin == "model"
                   else ua.StatusCodes.Uncertain)
    return int(ua.StatusCodes.Bad)


def _trace_operators(server: Any) -> None:
    """Tell method callbacks the calling session's user."""
    iserver = server.iserver
    create = iserver.create_session

    def create_session(name: str, *args: Any, **kwargs: Any) -> Any:
        session = create(name, *args, **kwargs)
        call = session.call

        async def traced(parameters: Any) -> Any:
            user = getattr(session, "user", None)
            operator = getattr(user, "name", None) or f"anonymous OPC UA session {session.name}"
            token = _OPERATOR.set(operator)
            try:
                return await call(parameters)
            finally:
                _OPERATOR.reset(token)

        session.call = traced
        return session

    iserver.create_session = create_session
