"""The live loop: OPC UA readings to the supervisor and store.

Readings → aligned samples → supervisor → store and publisher.

Time: the supervisor's clock is the readings' SourceTimestamp less a base kept in
the store (the first sample's second), so events read ``t = 812.3 s`` from the
start of the live record and a restart continues the same clock. A source whose
clock steps back (a restarted PLC or simulator) is re-based so that the
supervisor's time goes on increasing, by the wall-clock time that passed, and a
warning says so.

Record: every sample that produced events is committed at once, with a
checkpoint of the whole supervisor in the same transaction
(:func:`dpfdi.application.runner` semantics), and at least every
``checkpoint_period`` seconds otherwise; so ``kill -9`` loses no event or alarm
change that was published, and a restart resumes from the last checkpoint with
the live readings of now. No reading for the communication timeout (wall clock)
raises the link's communication-loss alarm, one for the link whatever the thrusters it
carries, naming the endpoint (:mod:`~dpfdi.opcua.link`) — never a sensor verdict — and
the first sample after it clears the alarm and sends each scheduler back to the safe
check. :mod:`~dpfdi.opcua.run` wires it to the source and the publisher.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time as clock
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dpfdi.errors import AccessDenied
from dpfdi.opcua.align import Aligner, Reading
from dpfdi.opcua.link import LinkAlarms
from dpfdi.store.sqlite import Store, StoreError
from dpfdi.supervisor.events import Event

if TYPE_CHECKING:
    from dpfdi.hmi.users import Users

__all__ = ["LIVE_KEY", "LiveLoop"]

_log = logging.getLogger(__name__)

#: Store state of the live loop: the clock's base and the source.
LIVE_KEY = "opcua-live"


def _members(supervisor: Any) -> dict[str, Any]:
    members = getattr(supervisor, "supervisors", None)
    return dict(members) if members is not None else {supervisor.options.source: supervisor}


class LiveLoop:
    """Feed aligned samples to the supervisor, store and publisher."""

    def __init__(
        self,
        supervisor: Any,
        store: Store,
        *,
        endpoint: str,
        period: float,
        staleness: float,
        instruments: list[str],
        publisher: Any = None,
        on_event: Callable[[Event], None] | None = None,
        checkpoint_period: float = 10.0,
        historian_period: float = 1.0,
    ) -> None:
        self.supervisor = supervisor
        self.store = store
        #: The people of the published server (roles: only an engineer shelves); ``None``:
        #: any named user may.
        self.users: Users | None = None
        self.period = period
        self.aligner = Aligner(instruments, period, staleness)
        self.publisher = publisher
        self.on_event = on_event
        self.checkpoint_period = checkpoint_period
        self.historian_period = historian_period
        self.endpoint = endpoint
        self.members = _members(supervisor)
        self.samples = 0
        self.events = 0
        self.connections = 0
        self.rebased = 0
        self.base: float | None = None
        self.last_arrival = clock.monotonic()
        self.last_commit = -math.inf
        self.last_record = -math.inf
        self.commit_soon = False
        self.latencies: list[float] = []
        self._signals: list[Any] = []  # historian frames
        self._written: list[Event] = []
        self._queue: asyncio.Queue[list[tuple[float, dict[str, float]]]] = asyncio.Queue()
        self.alarms = LinkAlarms.adopt(supervisor.alarms, endpoint)
        self._restore()
        self._link_alarms()

    def _link_alarms(self) -> None:
        """Every scheduler files its communication loss under the link's alarm."""
        self.supervisor.alarms = self.alarms
        for member in self.members.values():
            member.alarms = self.alarms

    def _restore(self) -> None:
        from dpfdi.application.runner import CHECKPOINT_KEY

        saved = self.store.load_state(CHECKPOINT_KEY)
        live = self.store.load_state(LIVE_KEY)
        if saved is None:
            return
        if live is None:
            raise StoreError(f"{self.store.path} holds the record of a replay, not of a live "
                             "source: give another --db")
        fleet = hasattr(self.supervisor, "supervisors")
        if fleet != ("thrusters" in saved["supervisor"]):
            raise StoreError(f"{self.store.path} holds the run of another kind of plant than "
                             "this one (a vessel's thrusters or one system): give another --db")
        self.supervisor.set_state(saved["supervisor"])
        self.members = _members(self.supervisor)
        self.base = float(live["base"])
        self.alarms = LinkAlarms.adopt(self.supervisor.alarms, self.endpoint,
                                       int(live.get("link_sequence", 0)))
        self.samples = int(saved.get("position", 0))
        last = saved.get("last_record")
        self.last_record = -math.inf if last is None else float(last)

    # -- input -------------------------------------------------------------------------
    def readings(self, batch: list[Reading]) -> None:
        """Readings of one publish response (the source's callback)."""
        samples = self.aligner.push(batch)
        if samples:
            self._queue.put_nowait(samples)

    def link(self, up: bool) -> None:
        """The source's link came up or went down."""
        self.aligner.reset()
        if up:
            self.connections += 1

    async def consume(self, stop: asyncio.Event) -> None:
        """Process the aligned samples until ``stop``."""
        while not stop.is_set():
            try:
                samples = await asyncio.wait_for(self._queue.get(), timeout=0.25)
            except TimeoutError:
                await self._silence()
                continue
            for stamp, values in samples:
                await self.sample(stamp, values)
                await asyncio.sleep(0)  # a backlog must not starve the OPC UA sessions

    async def sample(self, stamp: float, values: Mapping[str, float]) -> None:
        """One aligned sample at source time ``stamp`` [s, epoch]."""
        from dpfdi.supervisor.historian import historian_frames

        supervisor = self.supervisor
        now = clock.monotonic()
        if supervisor.last_time is None and all(math.isnan(v) for v in values.values()):
            return  # the record starts with the first reading (not a server still waiting)
        if self.base is None:
            self.base = math.floor(stamp)
        time = round(stamp - self.base, 6)
        last = supervisor.last_time
        if last is not None and time <= last:
            steps = max(1, round((now - self.last_arrival) / self.period))
            time = round(last + steps * self.period, 6)
            self.base = stamp - time
            self.rebased += 1
            supervisor.emit(time, "warning", "the source's clock stepped back (restarted?): "
                            "the supervisor's time goes on from its last sample")
        self.last_arrival = now
        # In a worker thread: an isolation's computation must not stall the OPC UA sessions.
        events = self.alarms.link_events(
            await asyncio.to_thread(supervisor.update, time, dict(values)))
        self.samples += 1
        if time - self.last_record >= self.historian_period - 1e-9:
            self.last_record = time
            self._signals.extend(historian_frames(supervisor))
        if self.publisher is not None:
            await self._publish(self.publisher.sample(stamp, self.members))
            self.latencies.append(clock.time() - stamp)
        if (events or self.commit_soon or time - self.last_commit >= self.checkpoint_period
                or self._shelf_due(time)):
            await self.commit(events)

    async def _silence(self) -> None:
        """No sample: check the communication timeout on the wall clock."""
        last = self.supervisor.last_time
        if last is None:
            return
        self.supervisor.tick(last + (clock.monotonic() - self.last_arrival))
        events = self.alarms.link_events(self.supervisor.drain())
        if events or self.commit_soon:
            await self.commit(events)

    async def commit(self, events: list[Event]) -> None:
        """Write events, alarms, signals and a checkpoint; publish."""
        from dpfdi.application import runner

        self._written = []
        events = self.alarms.link_events([*events, *self.supervisor.drain()])
        with self.store.transaction():
            self.store.save_state(LIVE_KEY, {"base": self.base,
                                             "link_sequence": self.alarms.sequence})
            self.events += runner._commit(self.store, self.supervisor, events, self._signals,
                                          self.samples, self.last_record, self._wrote)
        self._signals = []
        self.commit_soon = False
        last = self.supervisor.last_time
        self.last_commit = last if last is not None else self.last_commit
        if self.publisher is not None:
            await self._publish(self.publisher.events(
                self._written, self.supervisor.alarms.alarms(), self.base or 0.0))

    async def _publish(self, update: Any) -> None:
        """Publish; a failure is logged and supervision goes on."""
        try:
            await update
        except Exception:
            _log.exception("publishing on OPC UA failed; supervision goes on")

    def _wrote(self, event: Event) -> None:
        self._written.append(event)
        if self.on_event is not None:
            self.on_event(event)

    def acknowledge(self, alarm_id: int, operator: str, comment: str) -> Any:
        """Record an OPC UA client's acknowledgment as ``dpfdi ack`` does."""
        from dpfdi.application.acknowledge import acknowledge

        acknowledge(Path(self.store.path), alarm_id, operator, comment)
        self.commit_soon = True
        return self.store.alarm(alarm_id)

    def comment(self, alarm_id: int, operator: str, text: str) -> Any:
        """Record an OPC UA client's comment in the alarm's record, as ``dpfdi comment``."""
        from dpfdi.application.commands import record_comment

        record_comment(self.store, alarm_id, operator, text, time=self.supervisor.last_time)
        return self.store.alarm(alarm_id)

    def shelve(self, alarm_id: int, operator: str, seconds: float) -> Any:
        """Record an OPC UA client's TimedShelve as ``dpfdi shelve`` does."""
        return self._act("shelve", alarm_id, operator, seconds)

    def unshelve(self, alarm_id: int, operator: str) -> Any:
        """Record an OPC UA client's Unshelve as ``dpfdi unshelve`` does."""
        return self._act("unshelve", alarm_id, operator, None)

    def shelve_until_clear(self, alarm_id: int, operator: str) -> Any:
        """Record an OPC UA client's OneShotShelve as ``dpfdi shelve --until-clear`` does."""
        return self._act("shelve-until-clear", alarm_id, operator, None)

    def _act(self, action: str, alarm_id: int, operator: str, duration: float | None) -> Any:
        from dpfdi.application.commands import ACTIONS, record_action

        role = None
        if self.users is not None:
            user = self.users.get(operator)
            role = None if user is None else user.role.value
            if user is None or not user.may(engineer_only=ACTIONS[action][1]):
                raise AccessDenied(f"{operator} may not {action} alarm {alarm_id}: the action "
                                   "is an engineer's, as at the operator station")
        record_action(self.store, action, [alarm_id], operator, duration=duration, role=role,
                      time=self.supervisor.last_time)
        self.commit_soon = True
        return self.store.alarm(alarm_id)

    def _shelf_due(self, time: float) -> bool:
        """Whether a shelf of the supervisor's alarm list ends by ``time``."""
        return any(a.shelved_until is not None and a.shelved_until <= time
                   for a in self.supervisor.alarms.alarms())
