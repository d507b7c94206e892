"""``dpfdi run --source opcua:``: the source, the live loop and the publisher wired together.

:func:`run_live` maps every instrument to its node (:func:`instrument_nodes`), reads
the server at ``url`` (:class:`~dpfdi.opcua.source.OpcUaSource`), feeds the supervisor
through the :class:`~dpfdi.opcua.live.LiveLoop` and, with ``publish``, serves its answer
(:class:`~dpfdi.opcua.publisher.Publisher`) until stopped or for ``duration`` seconds.
"""

from __future__ import annotations

import asyncio
import os
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dpfdi.application.commands import RUNNER_KEY
from dpfdi.errors import ConfigError
from dpfdi.opcua.live import LiveLoop
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.events import Event

if TYPE_CHECKING:
    from dpfdi.hmi.users import Users

__all__ = ["LiveSummary", "instrument_nodes", "run_live"]


@dataclass(frozen=True)
class LiveSummary:
    """What a live run did."""

    samples: int
    events: int
    connections: int
    rebased: int


def instrument_nodes(plant: Any, names: tuple[str, ...], where: str) -> dict[str, str]:
    """Each instrument's NodeId or browse path.

    Keys are ``T1.ia`` for a vessel, ``ia`` for one system.
    """
    section = plant.opcua
    if section is None:
        raise ConfigError(f"{where}: an opcua: source needs an [opcua] table (node_template "
                          "or nodes, security, credentials)")
    nodes: dict[str, str] = {}
    for thruster in names or (None,):
        for instrument in plant.instruments:
            key = f"{thruster}.{instrument.name}" if thruster else instrument.name
            node = section.node(thruster, instrument.name, instrument.column)
            if node is None:
                raise ConfigError(f"{where}: opcua: instrument {key} has no node; add "
                                  f'nodes."{key}" = "ns=2;s=..." or a node_template')
            nodes[key] = node
    return nodes


def run_live(
    url: str,
    supervisor: Any,
    plant: Any,
    names: tuple[str, ...],
    db: Path,
    *,
    where: str,
    publish: str | None = None,
    duration: float | None = None,
    on_event: Callable[[Event], None] | None = None,
    on_ready: Callable[[str | None], None] | None = None,
    checkpoint_period: float = 10.0,
) -> LiveSummary:
    """Supervise the OPC UA server at ``url``.

    Until stopped (SIGTERM, SIGINT) or for ``duration`` seconds; publish at
    ``publish`` if given.
    """
    nodes = instrument_nodes(plant, names, where)
    section = plant.opcua
    if publish is not None and not publish.startswith("opc.tcp://"):
        raise ConfigError(f"--publish {publish!r}: expected opc.tcp://HOST:PORT")
    if not url.startswith("opc.tcp://"):
        raise ConfigError(f"--source opcua:{url}: expected opcua:opc.tcp://HOST:PORT")
    users = None
    if section.publish_users is not None:
        from dpfdi.hmi.users import Users

        users = Users.load(section.publish_users)
    from dpfdi.redundancy.compiled import warm

    warm()  # the compiled steps loaded now, not at the first block amid the OPC UA sessions
    return asyncio.run(_live(url, supervisor, plant, nodes, db, where, publish, duration,
                             on_event, on_ready, checkpoint_period, users))


async def _live(
    url: str, supervisor: Any, plant: Any, nodes: dict[str, str], db: Path, where: str,
    publish: str | None, duration: float | None, on_event: Callable[[Event], None] | None,
    on_ready: Callable[[str | None], None] | None, checkpoint_period: float,
    users: Users | None,
) -> LiveSummary:
    from dpfdi.opcua.publisher import Publisher
    from dpfdi.opcua.source import OpcUaSource

    section = plant.opcua
    period = 1.0 / plant.plant.sample_rate
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for number in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(number, stop.set)
    with Store(db) as store:
        store.save_state(RUNNER_KEY, {"pid": os.getpid()})  # shelves end by its clock
        live = LiveLoop(supervisor, store, endpoint=url, period=period,
                        staleness=section.staleness, instruments=list(nodes), on_event=on_event,
                        checkpoint_period=checkpoint_period)
        live.users = users
        publisher = None
        if publish is not None:
            members = live.members
            publisher = Publisher(
                publish,
                {name: tuple(member.system.variables) for name, member in members.items()},
                [group.name for group in next(iter(members.values())).system.groups],
                live.acknowledge, comment=live.comment, shelve=live.shelve,
                unshelve=live.unshelve, shelve_until_clear=live.shelve_until_clear,
                certificate=section.certificate,
                private_key=section.private_key,
                unencrypted=section.security_policy == "None", users=users,
                trusted_clients=section.publish_trusted_clients)
            live.publisher = publisher
            await publisher.start()
            await publisher.events([], supervisor.alarms.alarms(), live.base or 0.0)
        if on_ready is not None:
            on_ready(publisher.url if publisher is not None else None)
        source = OpcUaSource(url, section, nodes, period, where, live.readings, live.link)
        tasks = [asyncio.create_task(source.run(stop)), asyncio.create_task(live.consume(stop))]
        if duration is not None:
            loop.call_later(duration, stop.set)
        try:
            done, _ = await asyncio.wait(
                [*tasks, asyncio.create_task(stop.wait())], return_when=asyncio.FIRST_COMPLETED)
            for task in done:
                if task in tasks and task.exception() is not None:
                    raise task.exception()  # type: ignore[misc]
        finally:
            stop.set()
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await live.commit(supervisor.drain())
            if publisher is not None:
                await publisher.stop()
    return LiveSummary(live.samples, live.events, live.connections, live.rebased)
