"""The simulated DP vessel as an OPC UA server.

Every instrument of every thruster is a variable.

The vessel (:func:`dpfdi.plant.vessel.simulate_vessel`) is simulated for the
whole run at start; its readings are then served one sample at a time, at the
simulation's pace times ``speed``, each written with its SourceTimestamp (the
start's wall clock plus the simulated time), StatusCode Good and the
instrument's engineering units; before the first sample the StatusCode is
BadWaitingForInitialData. ``InjectFault("T2.n:bias=0.05")`` and
``ClearFault("T2.n")`` (``ClearFault("")``: every fault) on the ``Vessel``
object change the readings from the next sample on, in the ``--fault`` syntax
of :mod:`dpfdi.sensors.faults` (``@START[-END]`` optional: from now on).

Address space (namespace ``urn:dpfdi:simulated-vessel:instruments``, index 2)::

    Objects/Vessel                    ns=2;s=Vessel     InjectFault, ClearFault, SimulationTime
    Objects/Vessel/T1/ia              ns=2;s=T1.ia      Double [A], SourceTimestamp, Good
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time as clock
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dpfdi.errors import ConfigError
from dpfdi.sensors.faults import Fault, parse_thruster_faults

if TYPE_CHECKING:
    from dpfdi.hmi.users import Users

__all__ = ["NAMESPACE", "SimulatedVessel", "serve_vessel"]

#: Namespace URI of the simulated vessel's nodes.
NAMESPACE = "urn:dpfdi:simulated-vessel:instruments"


class SimulatedVessel:
    """The simulated vessel's readings, with faults injected live."""

    def __init__(
        self, duration: float, weather: str = "moderate", seed: int = 0,
        faults: list[str] | None = None, thrusters: tuple[str, ...] | None = None,
    ) -> None:
        from dpfdi.plant.environment import WEATHER_PRESETS
        from dpfdi.plant.layout import ThrusterLayout
        from dpfdi.plant.vessel import simulate_vessel
        from dpfdi.sensors.instruments import COLUMNS, DEFAULT_INSTRUMENTS
        from dpfdi.sensors.vessel import measure_vessel

        if weather not in WEATHER_PRESETS:
            raise ConfigError(f"--weather {weather!r}: expected one of "
                              f"{', '.join(WEATHER_PRESETS)}")
        names = ThrusterLayout().names
        unknown = [name for name in thrusters or () if name not in names]
        if unknown:
            raise ConfigError(f"--thrusters: unknown thruster {unknown[0]!r}; the vessel has "
                              f"{', '.join(names)}")
        self.thrusters = tuple(thrusters) if thrusters else names
        self.instruments = COLUMNS[1:]
        self.units = {i.name: i.unit for i in DEFAULT_INSTRUMENTS}
        table = measure_vessel(simulate_vessel(duration, weather, seed=seed), seed=seed)
        self.time = table["time"].to_numpy()
        self.columns = [c for c in table.columns
                        if c != "time" and c.partition(".")[0] in self.thrusters]
        self._clean = {c: table[c].to_numpy().copy() for c in self.columns}
        self.readings = {c: v.copy() for c, v in self._clean.items()}
        self.faults: dict[str, list[Fault]] = {}
        self._rng = np.random.default_rng(seed + 7919)
        for spec in faults or []:
            self.inject(spec, 0.0)

    @property
    def sample_rate(self) -> float:
        """Samples per second."""
        return float(1.0 / (self.time[1] - self.time[0]))

    def inject(self, spec: str, now: float) -> str:
        """Add a fault ``T2.n:bias=0.05[@START[-END]]``.

        Without ``@`` it is active from ``now``.
        """
        text = spec.strip()
        if "@" not in text:
            text = f"{text}@{now:.6g}"
        parsed = parse_thruster_faults([text], self.thrusters, self.instruments)
        (thruster, (fault,)), = parsed.items()
        column = f"{thruster}.{fault.sensor}"
        self.faults.setdefault(column, []).append(fault)
        self._recompute(column)
        return f"{column}: {fault.kind} from t = {fault.start:g} s"

    def clear(self, target: str, now: float) -> str:
        """End the faults of ``T2.n`` (every fault if empty) at ``now``."""
        target = target.strip()
        chosen = [c for c in self.faults if not target or c == target]
        if target and target not in self.readings:
            raise ConfigError(f"ClearFault {target!r}: unknown instrument; expected one of "
                              f"{', '.join(self.columns)} or '' for every fault")
        for column in chosen:
            self.faults[column] = [
                dataclasses.replace(f, end=now) if f.end is None or f.end > now else f
                for f in self.faults[column] if f.start < now
            ]
            self._recompute(column)
        return f"cleared the faults of {', '.join(chosen) or 'no instrument'}"

    def _recompute(self, column: str) -> None:
        values = self._clean[column]
        for fault in self.faults.get(column, []):
            values = fault.apply(self.time, values, self._rng)
        self.readings[column] = values


async def serve_vessel(
    vessel: SimulatedVessel,
    endpoint: str,
    *,
    speed: float = 1.0,
    certificate: str | Path | None = None,
    private_key: str | Path | None = None,
    unencrypted: bool = False,
    users: Users | None = None,
    on_ready: Callable[[str], None] | None = None,
    wait_for_client: bool = False,
    trusted_clients: str | Path | None = None,
) -> None:
    """Serve the readings at ``speed`` times real time to the end.

    ``wait_for_client``: the simulated time starts when a client first subscribes to
    a variable, so that a run is repeatable from its first sample;
    ``trusted_clients``: a folder of the client certificates accepted.
    """
    from asyncua import Server, ua

    from dpfdi.opcua.security import SIMULATOR_URI, secure_server, trust_list

    if not (math.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed {speed!r}: expected a positive factor")
    trusted = trust_list(trusted_clients, certificate)
    server = Server()
    await server.init()
    server.set_endpoint(endpoint)
    server.set_server_name("dpfdi simulated vessel")
    await server.set_application_uri(SIMULATOR_URI)
    await secure_server(server, certificate=certificate, private_key=private_key,
                        unencrypted=unencrypted, users=users,
                        trusted_clients=trusted)
    index = await server.register_namespace(NAMESPACE)
    root = await server.nodes.objects.add_object(ua.NodeId("Vessel", index), f"{index}:Vessel")
    simulation_time = await root.add_variable(ua.NodeId("Vessel.SimulationTime", index),
                                              f"{index}:SimulationTime", 0.0)
    nodes: dict[str, ua.NodeId] = {}
    for thruster in vessel.thrusters:
        folder = await root.add_object(ua.NodeId(thruster, index), f"{index}:{thruster}")
        for instrument in vessel.instruments:
            column = f"{thruster}.{instrument}"
            variable = await folder.add_variable(
                ua.NodeId(column, index), f"{index}:{instrument}",
                ua.Variant(float(vessel.readings[column][0]), ua.VariantType.Double))
            unit = vessel.units.get(instrument, "")
            await variable.add_property(
                ua.NodeId(f"{column}.EngineeringUnits", index), "EngineeringUnits",
                ua.EUInformation(DisplayName=ua.LocalizedText(unit),
                                 Description=ua.LocalizedText(unit)))
            await variable.write_value(ua.DataValue(
                ua.Variant(float(vessel.readings[column][0]), ua.VariantType.Double),
                StatusCode=ua.StatusCode(ua.StatusCodes.BadWaitingForInitialData)))
            nodes[column] = variable.nodeid
    state = {"now": 0.0}

    async def inject(parent: Any, spec: Any) -> Any:
        return _method(lambda: vessel.inject(str(spec.Value), state["now"]))

    async def clear(parent: Any, target: Any) -> Any:
        return _method(lambda: vessel.clear(str(target.Value), state["now"]))

    text = [ua.VariantType.String]
    await root.add_method(ua.NodeId("Vessel.InjectFault", index), f"{index}:InjectFault",
                          inject, text, text)
    await root.add_method(ua.NodeId("Vessel.ClearFault", index), f"{index}:ClearFault",
                          clear, text, text)
    subscribed = asyncio.Event()

    def created(event: Any, dispatcher: Any) -> None:
        subscribed.set()

    from asyncua.common.callback import CallbackType

    server.subscribe_server_callback(CallbackType.ItemSubscriptionCreated, created)
    async with server:
        url = f"opc.tcp://{server.bserver.hostname}:{server.bserver.port}"
        if on_ready is not None:
            on_ready(url)
        if wait_for_client:
            await subscribed.wait()
        loop = asyncio.get_running_loop()
        start, epoch = loop.time(), clock.time()
        for k, time in enumerate(vessel.time.tolist()):
            # Always yield: a server that falls behind must still answer its clients.
            await asyncio.sleep(max(0.0, start + time / speed - loop.time()))
            state["now"] = time
            stamp = datetime.fromtimestamp(epoch + time, UTC)
            for column, node in nodes.items():
                value = ua.DataValue(ua.Variant(float(vessel.readings[column][k]),
                                                ua.VariantType.Double),
                                     SourceTimestamp=stamp, ServerTimestamp=stamp)
                await server.write_attribute_value(node, value)
            await server.write_attribute_value(
                simulation_time.nodeid, ua.DataValue(ua.Variant(time, ua.VariantType.Double),
                                                     SourceTimestamp=stamp))


def _method(action: Callable[[], str]) -> Any:
    """A method's result: its message, or BadInvalidArgument."""
    from asyncua import ua

    try:
        message = action()
    except ConfigError as error:
        return ua.CallMethodResult(StatusCode=ua.StatusCode(ua.StatusCodes.BadInvalidArgument),
                                   OutputArguments=[ua.Variant(str(error), ua.VariantType.String)])
    return [ua.Variant(message, ua.VariantType.String)]
