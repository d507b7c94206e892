"""Alarms as OPC UA AlarmConditionType conditions, with a real asyncua client.

The publisher serves on 127.0.0.1 (an ephemeral port) in this process; its
acknowledgments and comments are recorded in a real store by the live loop of
``dpfdi run --source opcua:`` (as ``dpfdi ack`` records an acknowledgment).
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua

from dpfdi.configuration import default_config
from dpfdi.hmi.users import Users, add_user
from dpfdi.opcua.live import LiveLoop
from dpfdi.opcua.publisher import Publisher
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.alarms import AlarmManager, Priority
from dpfdi.supervisor.fleet import Fleet

#: Servers and clients on sockets: left to ``make test``, as every OPC UA test.
pytestmark = pytest.mark.slow

#: Wall-clock limit of a wait, only reached on a failure.
LIMIT = 1200.0


class Events:
    """Events a client receives."""

    def __init__(self) -> None:
        self.received: list[Any] = []

    def event_notification(self, event: Any) -> None:
        self.received.append(event)

    def status_change_notification(self, status: Any) -> None:
        pass


async def until(check: Callable[[], Any], what: str) -> Any:
    deadline = time.monotonic() + LIMIT
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        await asyncio.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def users_file(folder: Path, role: str = "engineer", **passwords: str) -> Users:
    """Users as an operator station's users file gives them (argon2 hashes)."""
    for name, password in passwords.items():
        add_user(folder / "users.toml", name, role, password)
    return Users.load(folder / "users.toml")


@dataclass
class Session:
    """A shelving client's session on the live loop's publisher."""

    client: Client
    events: Events
    feed: Callable[..., Awaitable[None]]
    shelving: Any
    state: Any
    state_id: Any

    async def shown(self) -> tuple[str, Any]:
        return (await self.state.read_value()).Text, await self.state_id.read_value()


@asynccontextmanager
async def shelving_session(live: LiveLoop) -> AsyncIterator[Session]:
    """The publisher started, two samples fed, chief connected and subscribed to events.

    The supervisor's time t is base + t on the readings' clock, which the wall clock has
    passed: UnshelveTime counts down on the wall clock."""
    url = await live.publisher.start()
    base = float(math.floor(time.time()) - 10)

    async def feed(*times: float) -> None:
        for t in times:
            await live.sample(base + t, {"T1.n": 1.5, "T2.n": 1.5})

    client = Client(url, timeout=LIMIT)
    try:
        await feed(0.0, 5.0)
        await live.commit([])
        client.set_user("chief")
        client.set_password("engine-secret")
        await client.connect()
        events = Events()
        subscription = await client.create_subscription(50, events)
        await subscription.subscribe_events(
            client.nodes.server, client.get_node(ua.ObjectIds.AlarmConditionType))
        yield Session(client, events, feed, client.get_node("ns=2;s=Alarm.1.ShelvingState"),
                      client.get_node("ns=2;s=Alarm.1.ShelvingState.CurrentState"),
                      client.get_node("ns=2;s=Alarm.1.ShelvingState.CurrentState.Id"))
    finally:
        await client.disconnect()
        await live.publisher.stop()


def live_loop(store: Store, alarms: AlarmManager | None = None) -> LiveLoop:
    """The live loop of T1 and T2 on ``store``, its alarm list ``alarms`` if given."""
    fleet = Fleet.from_config(default_config(), {}, ["T1", "T2"])
    if alarms is not None:
        fleet.alarms.set_state(alarms.get_state())
    return LiveLoop(fleet, store, endpoint="opc.tcp://plc:4840", period=0.1, staleness=0.5,
                    instruments=["T1.n", "T2.n"])


def _standing_sensor_fault(db: Path) -> AlarmManager:
    alarms = AlarmManager()
    alarms.activate("T2/n/sensor-fault", time=812.3, source="T2", sensor="n",
                    kind="sensor-fault", priority=Priority.HIGH,
                    message="n: bias 0.049 (0.046 … 0.052) on the shaft speed")
    with Store(db) as store:
        for alarm in alarms.alarms():
            store.save_alarm(alarm)
    return alarms


def test_a_late_client_gets_the_condition_acknowledges_and_comments_it_into_the_store(
    tmp_path: Path,
) -> None:
    db = tmp_path / "live.db"
    alarms = _standing_sensor_fault(db)
    with Store(db) as store:
        live = live_loop(store)
        publisher = Publisher("opc.tcp://127.0.0.1:0", {"T1": ("shaft_speed",),
                                                        "T2": ("shaft_speed",)},
                              ["ia", "n"], live.acknowledge, comment=live.comment,
                              unencrypted=True, users=users_file(tmp_path, dpo="bridge-secret"))
        seen = asyncio.run(_scenario(publisher, alarms))
    raised, acked, commented = seen["raised"], seen["acked"], seen["commented"]
    assert seen["type"] == ua.NodeId(ua.ObjectIds.AlarmConditionType)
    assert getattr(raised, "ActiveState/Id") and not getattr(raised, "AckedState/Id")
    assert raised.Severity == 800 and "bias 0.049" in raised.Message.Text
    assert raised.ConditionName == "T2/n/sensor-fault"
    assert raised.SourceNode == ua.NodeId("T2", 2)
    assert getattr(acked, "ActiveState/Id") and acked.ClientUserId == "dpo"
    assert acked.Comment.Text == "speed pick-up replaced"
    assert (seen["acked_before"], seen["acked_after"], seen["active_after"]) == (
        False, True, True)
    assert "bias 0.049" in seen["message"].Text
    with Store(db) as store:
        alarm = store.alarm(1)
        notes = [(e.data.get("operator"), e.data.get("comment"))
                 for e in store.events(kind="alarm")]
        comments = [(c.operator, c.text, c.action) for c in store.comments(1)]
    assert alarm is not None and alarm.acknowledged_by == "dpo"
    assert alarm.state.value == "active-acknowledged"
    assert getattr(commented, "AckedState/Id") and commented.ClientUserId == "dpo"
    assert notes == [("dpo", "speed pick-up replaced"), ("dpo", "spare pick-up fitted")]
    assert comments == [("dpo", "speed pick-up replaced", "acknowledge"),
                        ("dpo", "spare pick-up fitted", "comment")]


async def _scenario(publisher: Publisher, alarms: AlarmManager) -> dict[str, Any]:
    """A client connects after the alarm, refreshes, acknowledges and comments."""
    url = await publisher.start()
    client = Client(url, timeout=LIMIT)
    try:
        # The alarm is raised before the client connects.
        await publisher.events([], alarms.alarms(), 1.8e9)
        client.set_user("dpo")
        client.set_password("bridge-secret")
        await client.connect()
        events = Events()
        subscription = await client.create_subscription(50, events)
        await subscription.subscribe_events(
            client.nodes.server, client.get_node(ua.ObjectIds.AlarmConditionType))
        await client.nodes.server.call_method(
            ua.NodeId(ua.ObjectIds.ConditionType_ConditionRefresh),
            ua.Variant(subscription.subscription_id, ua.VariantType.UInt32))
        raised = await until(lambda: next(
            (e for e in events.received if getattr(e, "SourceName", None) == "T2.n"), None),
            "the refreshed condition")
        condition = client.get_node(raised.NodeId)
        type_definition = await condition.read_type_definition()
        acked_before = await client.get_node("ns=2;s=Alarm.1.AckedState.Id").read_value()
        with pytest.raises(ua.UaStatusCodeError, match="BadEventIdUnknown"):
            await condition.call_method(ua.NodeId("Alarm.1.Acknowledge", 2),
                                        ua.Variant(b"not-an-event", ua.VariantType.ByteString),
                                        ua.LocalizedText("wrong event"))
        await condition.call_method(ua.NodeId("Alarm.1.Acknowledge", 2),
                                    ua.Variant(raised.EventId, ua.VariantType.ByteString),
                                    ua.LocalizedText("speed pick-up replaced"))
        acked = await until(lambda: next(
            (e for e in events.received if getattr(e, "AckedState/Id", False)), None),
            "the acknowledged condition's event")
        with pytest.raises(ua.UaStatusCodeError, match="BadConditionBranchAlreadyAcked"):
            await condition.call_method(
                ua.NodeId(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge),
                ua.Variant(acked.EventId, ua.VariantType.ByteString),
                ua.LocalizedText("again"))
        with pytest.raises(ua.UaStatusCodeError, match="BadNotSupported"):
            await condition.call_method(ua.NodeId("Alarm.1.Disable", 2))
        count = len(events.received)
        await condition.call_method(ua.NodeId(ua.ObjectIds.ConditionType_AddComment),
                                    ua.Variant(acked.EventId, ua.VariantType.ByteString),
                                    ua.LocalizedText("spare pick-up fitted"))
        commented = await until(lambda: next(
            (e for e in events.received[count:] if e.Comment.Text == "spare pick-up fitted"),
            None), "the commented condition's event")
        return {
            "raised": raised, "acked": acked, "commented": commented, "type": type_definition,
            "acked_before": acked_before,
            "acked_after": await client.get_node("ns=2;s=Alarm.1.AckedState.Id").read_value(),
            "active_after": await client.get_node("ns=2;s=Alarm.1.ActiveState.Id").read_value(),
            "message": await client.get_node("ns=2;s=Alarm.1.Message").read_value(),
        }
    finally:
        await client.disconnect()
        await publisher.stop()


def test_a_client_shelves_and_unshelves_an_alarm_and_a_shelf_ends_by_the_clock(
    tmp_path: Path,
) -> None:
    db = tmp_path / "live.db"
    alarms = _standing_sensor_fault(db)
    with Store(db) as store:
        live = live_loop(store, alarms)
        live.publisher = Publisher(
            "opc.tcp://127.0.0.1:0", {"T1": ("shaft_speed",), "T2": ("shaft_speed",)},
            ["ia", "n"], live.acknowledge, comment=live.comment, shelve=live.shelve,
            unshelve=live.unshelve, unencrypted=True,
            users=users_file(tmp_path, chief="engine-secret"))
        seen = asyncio.run(_shelving(live))
        transitions = [(t.to_state.value, t.operator, t.reason) for t in store.transitions(1)]
        after = store.alarm(1)
    unshelved_state = ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_Unshelved)
    timed_state = ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_TimedShelved)
    assert seen["before"] == ("Unshelved", unshelved_state)
    assert seen["shelved"] == ("TimedShelved", timed_state)
    assert 0 < seen["unshelve_time"] <= 600_000.0 and seen["max_time"] == 12 * 3600 * 1000.0
    # SuppressedOrShelved, Retain, ShelvingState/CurrentState/Id
    assert seen["shelved_event"] == (True, True, timed_state)
    assert (seen["stored"].state.value, seen["stored"].shelved_until) == ("shelved", 5.0 + 600.0)
    assert seen["refusals"] == ["BadShelvingTimeOutOfRange", "BadConditionAlreadyShelved",
                                "BadNotSupported", "BadConditionNotShelved"]
    assert seen["unshelved"] == ("Unshelved", "active-unacknowledged", False)
    assert seen["reappeared"] == ("Unshelved", True, False, unshelved_state)
    assert after is not None and after.state.value == "active-unacknowledged"
    assert transitions == [
        ("shelved", "chief", "shelved until 605 s"),
        ("active-unacknowledged", "chief", "unshelved"),
        ("shelved", "chief", "shelved until 7.2 s"),
        ("active-unacknowledged", None, "shelf expired at 7.3 s")]


async def _shelving(live: LiveLoop) -> dict[str, Any]:
    """TimedShelve for 10 min, refusals, Unshelve; a shelf of 2 s that the clock ends."""
    async with shelving_session(live) as session:
        client, events, feed, shelving = (session.client, session.events, session.feed,
                                          session.shelving)
        shown = session.shown

        before = await shown()
        refusals = []

        async def refused(method: Any, *arguments: Any) -> None:
            with pytest.raises(ua.UaStatusCodeError) as error:
                await shelving.call_method(method, *arguments)
            refusals.append(type(error.value).__name__)

        timed = ua.NodeId("Alarm.1.ShelvingState.TimedShelve", 2)
        await refused(timed, ua.Variant(13 * 3600 * 1000.0, ua.VariantType.Double))
        await shelving.call_method(timed, ua.Variant(600_000.0, ua.VariantType.Double))
        shelved_event = await until(lambda: next(
            (e for e in events.received if e.SuppressedOrShelved), None), "the shelved event")
        shelved = await shown()
        unshelve_time = await client.get_node(
            "ns=2;s=Alarm.1.ShelvingState.UnshelveTime").read_value()
        max_time = await client.get_node("ns=2;s=Alarm.1.MaxTimeShelved").read_value()
        with Store(live.store.path) as store:
            stored = store.alarm(1)
        await feed(5.1)  # the supervisor applies the shelf
        await refused(ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_TimedShelve),
                      ua.Variant(60_000.0, ua.VariantType.Double))
        await refused(ua.NodeId("Alarm.1.ShelvingState.OneShotShelve", 2))
        await shelving.call_method(ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_Unshelve))
        await refused(ua.NodeId("Alarm.1.ShelvingState.Unshelve", 2))
        await feed(5.2)  # the supervisor applies the unshelve
        unshelved_alarm = live.supervisor.alarms.get(1)
        unshelved = ((await shown())[0], unshelved_alarm.state.value,
                     await client.get_node("ns=2;s=Alarm.1.SuppressedOrShelved").read_value())
        # A shelf of 2 s, recorded at the last sample's time (5.2 s, until 7.2 s) and applied
        # by the supervisor at its next one (5.3 s, until 7.3 s), ends at the sample of 7.5 s.
        await shelving.call_method(timed, ua.Variant(2000.0, ua.VariantType.Double))
        count = len(events.received)
        await feed(5.3, 6.0, 7.5)
        back = await until(lambda: next(
            (e for e in events.received[count:] if not e.SuppressedOrShelved), None),
            "the condition after the shelf's end")
        reappeared = ((await shown())[0], back.Retain, back.SuppressedOrShelved,
                      getattr(back, "ShelvingState/CurrentState/Id"))
        return {"before": before, "shelved": shelved, "unshelve_time": unshelve_time,
                "max_time": max_time, "stored": stored, "refusals": refusals,
                "shelved_event": (shelved_event.SuppressedOrShelved, shelved_event.Retain,
                                  getattr(shelved_event, "ShelvingState/CurrentState/Id")),
                "unshelved": unshelved, "reappeared": reappeared}


def test_a_client_shelves_an_alarm_until_its_condition_clears(tmp_path: Path) -> None:
    db = tmp_path / "live.db"
    alarms = _standing_sensor_fault(db)
    with Store(db) as store:
        live = live_loop(store, alarms)
        live.publisher = Publisher(
            "opc.tcp://127.0.0.1:0", {"T1": ("shaft_speed",), "T2": ("shaft_speed",)},
            ["ia", "n"], live.acknowledge, shelve=live.shelve, unshelve=live.unshelve,
            shelve_until_clear=live.shelve_until_clear, unencrypted=True,
            users=users_file(tmp_path, chief="engine-secret"))
        seen = asyncio.run(_one_shot(live))
        transitions = [(t.to_state.value, t.operator, t.reason) for t in store.transitions(1)]
        after = store.alarm(1)
    one_shot = ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_OneShotShelved)
    unshelved = ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_Unshelved)
    assert seen["executable"] == (True, True)
    assert seen["shelved"] == ("OneShotShelved", one_shot)
    # SuppressedOrShelved, Retain, ShelvingState/CurrentState/Id
    assert seen["shelved_event"] == (True, True, one_shot)
    # Until the condition clears, at the latest MaxTimeShelved: UnshelveTime counts it down.
    assert 0.0 < seen["unshelve_time"] <= seen["max_time"] == 12 * 3600 * 1000.0
    stored = seen["stored"]
    assert (stored.state.value, stored.shelved_until_clear) == ("shelved", True)
    assert stored.shelved_until is not None  # the longest shelf bounds it
    assert seen["applied"] is True
    assert seen["refusals"] == ["BadConditionAlreadyShelved", "BadConditionAlreadyShelved",
                                "BadInvalidState"]
    assert seen["cleared"] == ("Unshelved", False, False, unshelved)
    assert after is not None and (after.state.value, after.shelved_until_clear) == (
        "normal", False)
    assert transitions == [("shelved", "chief", "shelved until it clears")]


async def _one_shot(live: LiveLoop) -> dict[str, Any]:
    """OneShotShelve, refusals while shelved, the condition clears and the shelf ends."""
    async with shelving_session(live) as session:
        client, events, feed, shelving = (session.client, session.events, session.feed,
                                          session.shelving)
        state, state_id = session.state, session.state_id
        method = client.get_node("ns=2;s=Alarm.1.ShelvingState.OneShotShelve")
        executable = tuple([(await method.read_attribute(attribute)).Value.Value
                            for attribute in (ua.AttributeIds.Executable,
                                              ua.AttributeIds.UserExecutable)])
        await shelving.call_method(method.nodeid)
        shelved_event = await until(lambda: next(
            (e for e in events.received if e.SuppressedOrShelved), None), "the shelved event")
        shelved = ((await state.read_value()).Text, await state_id.read_value())
        unshelve_time = await client.get_node(
            "ns=2;s=Alarm.1.ShelvingState.UnshelveTime").read_value()
        max_time = await client.get_node("ns=2;s=Alarm.1.MaxTimeShelved").read_value()
        with Store(live.store.path) as store:
            stored = store.alarm(1)
        await feed(5.1, 6.0)  # the supervisor applies the shelf; no clock ends it
        applied = live.supervisor.alarms.get(1).shelved_until_clear
        refusals = []
        for call in ((ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_OneShotShelve),),
                     (ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_TimedShelve),
                      ua.Variant(60_000.0, ua.VariantType.Double))):
            with pytest.raises(ua.UaStatusCodeError) as error:
                await shelving.call_method(*call)
            refusals.append(type(error.value).__name__)
        count = len(events.received)
        live.supervisor.alarms.clear("T2/n/sensor-fault", time=6.1, reason="n agrees again")
        await live.commit([])
        back = await until(lambda: next(
            (e for e in events.received[count:] if not e.SuppressedOrShelved), None),
            "the condition after its condition cleared")
        cleared = ((await state.read_value()).Text, back.Retain, back.SuppressedOrShelved,
                   getattr(back, "ShelvingState/CurrentState/Id"))
        with pytest.raises(ua.UaStatusCodeError) as error:  # its condition is gone now
            await shelving.call_method(method.nodeid)
        refusals.append(type(error.value).__name__)
        return {"executable": executable, "shelved": shelved, "unshelve_time": unshelve_time,
                "max_time": max_time, "stored": stored, "applied": applied,
                "refusals": refusals, "cleared": cleared,
                "shelved_event": (shelved_event.SuppressedOrShelved, shelved_event.Retain,
                                  getattr(shelved_event, "ShelvingState/CurrentState/Id"))}


@pytest.mark.parametrize("role", [None, "operator"])
def test_only_an_engineer_s_session_may_shelve(tmp_path: Path, role: str | None) -> None:
    """An anonymous session, then an operator's (who may acknowledge): both refused."""
    db = tmp_path / "live.db"
    alarms = _standing_sensor_fault(db)
    users = None if role is None else users_file(tmp_path, role, dpo="bridge-secret")
    with Store(db) as store:
        live = live_loop(store)
        live.users = users
        publisher = Publisher("opc.tcp://127.0.0.1:0", {"T2": ("shaft_speed",)}, ["ia", "n"],
                              live.acknowledge, shelve=live.shelve, unshelve=live.unshelve,
                              unencrypted=True, users=users)

        async def shelve() -> str:
            url = await publisher.start()
            client = Client(url, timeout=LIMIT)
            if role is not None:
                client.set_user("dpo")
                client.set_password("bridge-secret")
            try:
                await publisher.events([], alarms.alarms(), 1.8e9)
                await client.connect()
                with pytest.raises(ua.UaStatusCodeError) as refused:
                    await client.get_node("ns=2;s=Alarm.1.ShelvingState").call_method(
                        ua.NodeId(ua.ObjectIds.ShelvedStateMachineType_TimedShelve),
                        ua.Variant(60_000.0, ua.VariantType.Double))
                return type(refused.value).__name__
            finally:
                await client.disconnect()
                await publisher.stop()

        assert asyncio.run(shelve()) == "BadUserAccessDenied"
        alarm = store.alarm(1)
        assert alarm is not None and alarm.state.value == "active-unacknowledged"
        assert store.transitions(1) == [] and store.load_state("commands") is None
