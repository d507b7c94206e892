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
Each alarm is an AlarmConditionType condition (OPC UA Part 9) with its events, its
Acknowledge and AddComment methods and its ShelvingState (TimedShelve, OneShotShelve, Unshelve;
:mod:`~dpfdi.opcua.conditions`); the running supervisor applies an acknowledgment or
a shelf at its next commit.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dpfdi.opcua.conditions import Conditions
from dpfdi.supervisor.alarms import Alarm
from dpfdi.supervisor.events import Event

if TYPE_CHECKING:
    from dpfdi.hmi.users import Users

__all__ = ["NAMESPACE", "Publisher"]

_log = logging.getLogger(__name__)

#: Namespace URI of the published nodes.
NAMESPACE = "urn:dpfdi:supervisor:signals"


class Publisher:
    """The OPC UA server of the supervisor's results.

    ``acknowledge(alarm_id, operator, comment)`` records an acknowledgment (the
    store's, as ``dpfdi ack``) and returns the alarm as recorded; it raises
    :class:`~dpfdi.errors.DpfdiError` when the alarm cannot be acknowledged;
    ``comment(alarm_id, operator, text)`` records a comment, ``shelve(alarm_id,
    operator, seconds)`` and ``unshelve(alarm_id, operator)`` a shelf and its end,
    ``shelve_until_clear(alarm_id, operator)`` a one-shot shelf
    (:class:`~dpfdi.opcua.conditions.Conditions`).
    """

    def __init__(
        self,
        endpoint: str,
        sources: Mapping[str, Sequence[str]],
        groups: Sequence[str],
        acknowledge: Callable[[int, str, str], Alarm | None],
        *,
        comment: Callable[[int, str, str], Alarm | None] | None = None,
        shelve: Callable[[int, str, float], Alarm | None] | None = None,
        unshelve: Callable[[int, str], Alarm | None] | None = None,
        shelve_until_clear: Callable[[int, str], Alarm | None] | None = None,
        certificate: str | Path | None = None,
        private_key: str | Path | None = None,
        unencrypted: bool = False,
        users: Users | None = None,
        trusted_clients: str | Path | None = None,
    ) -> None:
        self.endpoint = endpoint
        self.sources = {name: tuple(variables) for name, variables in sources.items()}
        self.groups = tuple(groups)
        self.conditions = Conditions(acknowledge, comment, shelve, unshelve, shelve_until_clear)
        from dpfdi.opcua.security import trust_list

        self._security = (certificate, private_key, unencrypted, users,
                          trust_list(trusted_clients, certificate))
        self.url = endpoint
        self._server: Any = None
        self._index = 2
        self._values: dict[str, Any] = {}
        self._source_nodes: dict[str, Any] = {}
        self._last_matrix: dict[str, Any] = {}
        self._last_text: dict[str, str] = {}

    async def start(self) -> str:
        """Start serving; return the URL (with the port chosen)."""
        from asyncua import Server, ua

        from dpfdi.opcua.conditions import trace_operators
        from dpfdi.opcua.security import PUBLISHER_URI, secure_server

        server = Server()
        server.iserver.bind_condition_methods = True  # ConditionRefresh
        await server.init()
        server.set_endpoint(self.endpoint)
        server.set_server_name("dpfdi supervisor")
        await server.set_application_uri(PUBLISHER_URI)
        certificate, private_key, unencrypted, users, trusted_clients = self._security
        await secure_server(server, certificate=certificate, private_key=private_key,
                            unencrypted=unencrypted, users=users,
                            trusted_clients=trusted_clients)
        trace_operators(server)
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
        alarms = await root.add_folder(ua.NodeId("Alarms", index), f"{index}:Alarms")
        await self.conditions.attach(server, alarms, index, self._source_nodes)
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
            await self.conditions.publish(alarm, epoch)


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


def _quality(quality: str, origin: str) -> int:
    from asyncua import ua

    if quality == "good":
        return int(ua.StatusCodes.Good)
    if quality == "uncertain":
        return int(ua.StatusCodes.UncertainSubstituteValue if origin == "model"
                   else ua.StatusCodes.Uncertain)
    return int(ua.StatusCodes.Bad)
