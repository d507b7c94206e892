"""The OPC UA source: subscribe, and reconnect when the link drops.

Each instrument's node is resolved (a NodeId, or a browse path from the Objects
folder) and checked — it must exist and hold a numeric scalar — before the
subscription starts; a wrong node is a configuration error naming the
instrument and the node, as is a server that refuses the credentials or the
security policy. The subscription samples at the model's sampling interval (and
publishes every quarter of it) and reports every new SourceTimestamp
(DataChangeTrigger StatusValueTimestamp), so a frozen sensor still reports. A
lost link is retried with exponential backoff (``reconnect_initial`` doubling up
to ``reconnect_max``); the supervisor, not this module, raises the
communication-loss alarm from the silence.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpfdi.configuration.opcua import OpcUaSection
from dpfdi.errors import SessionRefused
from dpfdi.opcua.align import Reading

__all__ = ["NUMERIC_TYPES", "OpcUaSource"]

_log = logging.getLogger(__name__)

#: DataType NodeIds (namespace 0) of the numeric scalars an instrument may hold:
#: SByte … Double, Number, Integer, UInteger, Decimal.
NUMERIC_TYPES = frozenset({2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 26, 27, 28, 50})

#: Status codes by which a server refuses the session: not worth retrying.
_REFUSALS = {
    "BadUserAccessDenied", "BadIdentityTokenRejected", "BadIdentityTokenInvalid",
    "BadSecurityPolicyRejected", "BadCertificateInvalid", "BadCertificateUntrusted",
    "BadSecurityChecksFailed", "BadCertificateUriInvalid", "BadApplicationSignatureInvalid",
}


@dataclass(frozen=True)
class _Item:
    key: str
    spec: str


class OpcUaSource:
    """Readings of the configured nodes, across reconnections.

    ``on_readings`` receives each publish response's readings together;
    ``on_link`` is told when the link comes up (``True``) or goes down.
    """

    def __init__(
        self,
        url: str,
        section: OpcUaSection,
        nodes: Mapping[str, str],
        period: float,
        where: str,
        on_readings: Callable[[list[Reading]], None],
        on_link: Callable[[bool], None] | None = None,
    ) -> None:
        self.url = url
        self.section = section
        self.items = [_Item(key, spec) for key, spec in nodes.items()]
        self.period = period
        self.where = where
        self.on_readings = on_readings
        self.on_link = on_link
        self.connected = False
        self.attempts = 0
        self._buffer: list[Reading] = []
        self._handles: dict[int, str] = {}

    async def run(self, stop: asyncio.Event) -> None:
        """Connect, subscribe and keep the link up until ``stop`` is set.

        Raises :class:`SessionRefused` when the server refuses the configuration.
        """
        delay = self.section.reconnect_initial
        while not stop.is_set():
            self.attempts += 1
            try:
                await self._session(stop)
                delay = self.section.reconnect_initial
            except SessionRefused:
                raise
            except (OSError, TimeoutError, ConnectionError) as error:
                _log.info("OPC UA link to %s: %s", self.url, error)
            except Exception as error:  # asyncua raises its own errors for a lost link
                if _refusal(error):
                    raise SessionRefused(
                        f"{self.url}: the server refused the session ({_status_name(error)}) "
                        f"for {self._identity()}") from None
                _log.info("OPC UA link to %s: %r", self.url, error)
            self._down()
            if stop.is_set():
                return
            try:
                await asyncio.wait_for(stop.wait(), timeout=delay)
            except TimeoutError:
                pass
            delay = min(2.0 * delay, self.section.reconnect_max)

    def _identity(self) -> str:
        section = self.section
        user = "anonymous" if section.anonymous else f"user {section.user!r}"
        certificate = (f" and certificate {section.certificate}"
                       if section.security_policy != "None" else "")
        return (f"{user} with security {section.security_policy}/{section.security_mode}"
                f"{certificate}")

    def _down(self) -> None:
        if self.connected:
            self.connected = False
            if self.on_link is not None:
                self.on_link(False)

    async def _session(self, stop: asyncio.Event) -> None:
        from asyncua import Client, ua

        from dpfdi.opcua.security import CLIENT_URI, read_password

        # The link is declared lost by a closed socket or a keep-alive unanswered for 5 s;
        # the supervisor's communication timeout counts the silence on its own.
        client = Client(self.url, timeout=10.0, watchdog_intervall=5.0)
        client.application_uri = CLIENT_URI
        client.name = "dpfdi"
        section = self.section
        if section.security_policy != "None":
            from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

            for key in ("certificate", "private_key", "server_certificate"):
                path = getattr(section, key)
                if path is not None and not Path(path).is_file():
                    raise SessionRefused(f"{self.where}: opcua.{key}: {path}: no such file")
            mode = getattr(ua.MessageSecurityMode, section.security_mode)
            if section.server_certificate is not None:
                await self._check_pinned(client, mode)
            await client.set_security(
                SecurityPolicyBasic256Sha256, str(section.certificate), str(section.private_key),
                server_certificate=section.server_certificate, mode=mode)
        if section.user is not None:
            client.set_user(section.user)
            client.set_password(read_password(section.password_file, section.password_env,
                                              self.where))
        await client.connect()
        try:
            nodes = [await self._resolve(client, item) for item in self.items]
            # Sampled at the model's interval, published four times as often: a reading
            # waits at most a quarter period in the server before it is sent.
            subscription = await client.create_subscription(self.period * 250.0, self)
            requests = []
            self._handles = {}
            for handle, (item, node) in enumerate(zip(self.items, nodes, strict=True), start=1):
                self._handles[handle] = item.key
                requests.append(self._request(node, handle))
            results = await subscription.create_monitored_items(requests)
            for item, result in zip(self.items, results, strict=True):
                if isinstance(result, ua.StatusCode):
                    raise SessionRefused(f"{self.where}: instrument {item.key}: node "
                                         f"{item.spec}: the server refuses to monitor it "
                                         f"({result.name})")
            self.connected = True
            self.attempts = 0
            if self.on_link is not None:
                self.on_link(True)
            while not stop.is_set():
                try:
                    await asyncio.wait_for(stop.wait(), timeout=0.5)
                except TimeoutError:
                    await client.check_connection()
        finally:
            try:
                await asyncio.wait_for(client.disconnect(), timeout=2.0)
            except Exception:  # the link is gone already
                client.disconnect_socket()

    async def _check_pinned(self, client: Any, mode: Any) -> None:
        """Refuse a server whose certificate is not the pinned one."""
        from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
        from asyncua.crypto.uacrypto import der_from_x509, x509_from_der

        from dpfdi.opcua.security import check_pinned

        pinned = str(self.section.server_certificate)
        endpoints = await client.connect_and_get_server_endpoints()
        offered = [e.ServerCertificate for e in endpoints
                   if e.SecurityPolicyUri == SecurityPolicyBasic256Sha256.URI
                   and e.SecurityMode == mode and e.ServerCertificate]
        if not offered:
            raise SessionRefused(f"{self.where}: {self.url} offers no Basic256Sha256 "
                                 f"{self.section.security_mode} endpoint with a certificate")
        check_pinned(pinned, der_from_x509(x509_from_der(offered[0])), self.url, self.where)

    def _request(self, node: Any, handle: int) -> Any:
        from asyncua import ua

        parameters = ua.MonitoringParameters()
        parameters.ClientHandle = handle
        parameters.SamplingInterval = self.period * 1000.0
        parameters.QueueSize = 256
        parameters.DiscardOldest = True
        parameters.Filter = ua.DataChangeFilter(Trigger=ua.DataChangeTrigger.StatusValueTimestamp)
        request = ua.MonitoredItemCreateRequest()
        request.ItemToMonitor = ua.ReadValueId(NodeId=node.nodeid,
                                               AttributeId=ua.AttributeIds.Value)
        request.MonitoringMode = ua.MonitoringMode.Reporting
        request.RequestedParameters = parameters
        return request

    async def _resolve(self, client: Any, item: _Item) -> Any:
        """The item's node, checked: it exists and holds a numeric scalar."""
        from asyncua import ua

        where = f"{self.where}: instrument {item.key}: node {item.spec}"
        if item.spec.startswith("/"):
            path = [part for part in item.spec.split("/") if part]
            try:
                node = await client.nodes.objects.get_child(path)
            except ua.UaStatusCodeError as error:
                raise SessionRefused(f"{where}: no such browse path on {self.url} "
                              f"({_status_name(error)})") from None
        else:
            try:
                nodeid = ua.NodeId.from_string(item.spec)
            except Exception:
                raise SessionRefused(f"{where}: not a NodeId (expected e.g. ns=2;s=T1.ia or "
                                     "i=2258, or a browse path /2:Vessel/2:T1/2:ia)") from None
            node = client.get_node(nodeid)
        try:
            node_class = await node.read_node_class()
            if node_class != ua.NodeClass.Variable:
                raise SessionRefused(f"{where}: is a {node_class.name}, not a variable")
            data_type = await node.read_data_type()
            rank = await node.read_value_rank()
        except ua.UaStatusCodeError as error:
            raise SessionRefused(f"{where}: does not exist on {self.url} "
                          f"({_status_name(error)})") from None
        numeric = data_type.NamespaceIndex == 0 and data_type.Identifier in NUMERIC_TYPES
        if not numeric or rank not in (-1, 0):
            name = await _type_name(client, data_type)
            shape = "scalar" if rank in (-1, 0) else f"array (value rank {rank})"
            raise SessionRefused(f"{where}: holds a {name} {shape}; expected a numeric scalar "
                          "(Double, Float or an integer type)")
        return node

    # -- subscription handler (asyncua calls these) ------------------------------------
    def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
        item = data.monitored_item
        key = self._handles.get(item.ClientHandle)
        if key is None:
            return
        datavalue = item.Value
        stamp = datavalue.SourceTimestamp or datavalue.ServerTimestamp
        if stamp is None:
            return
        good = datavalue.StatusCode is None or datavalue.StatusCode.is_good()
        number = _number(value) if good else math.nan
        good = good and math.isfinite(number)
        if not self._buffer:
            asyncio.get_running_loop().call_soon(self._flush)
        self._buffer.append(Reading(key, number, stamp.timestamp(), good))

    def status_change_notification(self, status: Any) -> None:
        _log.info("OPC UA subscription status: %s", status)

    def _flush(self) -> None:
        readings, self._buffer = self._buffer, []
        if readings:
            self.on_readings(readings)


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _status_name(error: BaseException) -> str:
    code = getattr(error, "code", None)
    if code is not None:
        from asyncua import ua

        try:
            return str(ua.StatusCode(code).name)
        except Exception:
            return f"status 0x{int(code):08X}"
    return type(error).__name__


def _refusal(error: BaseException) -> bool:
    return _status_name(error) in _REFUSALS or type(error).__name__ in _REFUSALS


async def _type_name(client: Any, data_type: Any) -> str:
    try:
        return str((await client.get_node(data_type).read_browse_name()).Name)
    except Exception:
        return str(data_type)
