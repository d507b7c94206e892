"""Run a supervisor on a stream and keep its permanent record in the store.

Events, alarm changes, verdicts and the validated-signal historian are written in one
transaction at least every ``commit_period`` seconds of wall clock (so a live stream
reaches the store's readers, the operator station, within that), with a checkpoint of
the whole supervisor every ``checkpoint_every`` samples (None: with every commit), at
the end, and whenever an operator's command was applied. A live thruster thus writes
its checkpoint once a minute rather than every second. A run killed between two
checkpoints loses only uncommitted work; restarted, it resumes from the last
checkpoint, replays the same samples deterministically and writes the same events —
each event's key makes a second write of it a no-op, a historian sample replaces
itself — so the store ends as an uninterrupted run's.

Operator commands (acknowledgments) reach a running supervisor through the
store's ``commands`` queue, read in the same transaction.
"""

from __future__ import annotations

import math
import os
import time as clock
from bisect import bisect_left
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from dpfdi.application.commands import apply_command, expire_shelves
from dpfdi.application.provenance import check_continuation
from dpfdi.errors import DpfdiError
from dpfdi.sources.blocks import Block, Sample, in_blocks
from dpfdi.store.sqlite import Store, StoreError
from dpfdi.supervisor.bulk import quiet_room, take_quiet
from dpfdi.supervisor.events import Event
from dpfdi.supervisor.fleet import Fleet
from dpfdi.supervisor.historian import HistorianFrame, historian_frames, taken_frames
from dpfdi.supervisor.scheduler import Supervisor

__all__ = ["RunSummary", "run"]

CHECKPOINT_KEY = "supervisor"
COMMANDS_KEY = "commands"
RUNNER_KEY = "runner"
RUN_KEY = "run"

#: Samples of a replay read ahead of the supervisor (as fast as possible only).
READ_AHEAD = 3000


@dataclass(frozen=True)
class RunSummary:
    """What a run did."""

    samples: int
    resumed_from: int
    events: int
    rejected: int
    problems: int
    run_number: int = 1


def run(
    samples: Callable[[], Iterator[Sample]],
    supervisor: Supervisor | Fleet,
    store: Store,
    *,
    speed: float | None = None,
    checkpoint_every: int | None = 100,
    commit_period: float | None = 1.0,
    historian_period: float = 1.0,
    on_event: Callable[[Event], None] | None = None,
    on_progress: Callable[[int, float], None] | None = None,
    on_sample: Callable[[float, list[Any]], None] | None = None,
    identity: Mapping[str, Any] | None = None,
    continuation: str = "auto",
) -> RunSummary:
    """Feed every sample to the supervisor; ``speed`` None is as fast as possible,
    1.0 is real time, 10.0 ten times faster. ``on_sample`` receives each sample's
    validated signals (the replay output).

    ``identity`` (:func:`~dpfdi.application.provenance.run_identity`) is recorded in the
    store; a store holding the run of another input is refused unless ``continuation``
    is ``resume`` (continue it) or ``new-run`` (a second run after the first one's records:
    its alarms keep their ids, new ones follow).
    """
    saved = store.load_state(CHECKPOINT_KEY)
    recorded = store.load_state(RUN_KEY)
    notice: str | None = None
    number = int(recorded["number"]) if recorded else 1
    if identity is not None:
        continues = check_continuation(store.path, recorded["identity"] if recorded else None,
                                       identity, continuation, saved)
        if not continues and (saved is not None or recorded is not None):
            number = number + 1 if recorded else 2
            saved = None
            _carry_alarms(store, supervisor)
            if store.has_signals():
                notice = (f"run {number} begins: the historian keeps one sample per signal and "
                          "time, so the earlier run's samples at the times this run records are "
                          "replaced; its events, alarms and verdicts are kept")
        store.save_state(RUN_KEY, {"number": number, "identity": dict(identity)})
    prefix = f"run{number}/" if number > 1 else ""
    position = 0
    if saved is not None:
        if isinstance(supervisor, Fleet) != ("thrusters" in saved["supervisor"]):
            held = "a vessel's thrusters" if "thrusters" in saved["supervisor"] else "one system"
            raise StoreError(f"{store.path} holds the run of {held}, a store of another kind "
                             "than this run's: give another --db")
        supervisor.set_state(saved["supervisor"])
        position = int(saved["position"])
    store.save_state(RUNNER_KEY, {"pid": os.getpid()})
    resumed_from = position
    pending: list[Event] = []
    recorded_at = None if saved is None else saved.get("last_record")
    last_record = -math.inf if recorded_at is None else float(recorded_at)  # None: none yet
    signals: list[HistorianFrame] = []
    saved_alarms: dict[int, Any] = {}  # the alarm records written, by id
    problems = 0
    written = 0
    started = clock.monotonic()
    committed = started
    first_time: float | None = None
    count = 0
    reader = None if speed is not None else _ReadAhead(samples(), supervisor, position)
    stream: Iterator[Sample] = samples() if reader is None else reader
    quiet = reader is not None and on_sample is None and isinstance(supervisor, Supervisor)
    for sample in stream:
        count += 1
        if count <= position:
            continue
        taken: list[float] = []
        if quiet and reader is not None and notice is None:
            # The samples from this one on that only need keeping, taken at once, up to
            # the next a checkpoint follows.
            room = (READ_AHEAD if checkpoint_every is None
                    else checkpoint_every - (count - 1) % checkpoint_every)
            taken, sample = reader.take_quiet(sample, room)
        if taken:
            count += len(taken) - 1
            recorded = []  # those the historian records
            for k, time in enumerate(taken):
                if time - last_record >= historian_period - 1e-9:
                    last_record = time
                    recorded.append(k)
            if recorded:
                signals.extend(taken_frames(supervisor, len(taken), recorded))
        else:
            if notice is not None:
                supervisor.emit(sample.time, "warning", notice)
                notice = None
            if speed is not None:
                first_time = sample.time if first_time is None else first_time
                due = started + (sample.time - first_time) / speed
                delay = due - clock.monotonic()
                if delay > 0:
                    clock.sleep(delay)
            for problem in sample.problems:
                problems += 1
                supervisor.emit(sample.time, "warning", problem)
            if not math.isfinite(sample.time):
                at = supervisor.last_time if supervisor.last_time is not None else 0.0
                supervisor.emit(at, "warning", f"row {sample.row}: no valid time; row skipped")
            else:
                supervisor.step(sample.time, sample.reading)
                if on_sample is not None:
                    on_sample(sample.time, supervisor.latest)
                if sample.time - last_record >= historian_period - 1e-9:
                    last_record = sample.time
                    signals.extend(historian_frames(supervisor))
        pending.extend(supervisor.drain())
        due_by_clock = commit_period is not None and clock.monotonic() - committed >= commit_period
        by_count = checkpoint_every is not None and count % checkpoint_every == 0
        if due_by_clock or by_count:
            committed = clock.monotonic()
            written += _commit(store, supervisor, pending, signals, count, last_record, on_event,
                               prefix, checkpoint=by_count or checkpoint_every is None,
                               saved=saved_alarms)
            pending, signals = [], []
            if on_progress is not None:
                on_progress(count, sample.time)
    pending.extend(supervisor.drain())
    written += _commit(store, supervisor, pending, signals, count, last_record, on_event, prefix,
                       saved=saved_alarms)
    return RunSummary(count, resumed_from, written, supervisor.rejected, problems, number)


class _ReadAhead:
    """The samples in order, read :data:`READ_AHEAD` at a time after the first ``skip``
    (in blocks: a chunk's readings stay one array until a sample is stepped alone);
    each chunk is announced to the supervisor's monitor (again to a new one), or to a
    vessel's fleet, and the group functions are evaluated over the whole chunk at once.
    A source that fails (a malformed line) fails after the samples read before it, as
    without reading ahead. :meth:`take_quiet` gives the supervisor the one just read and
    those after it that need only keeping, at once."""

    def __init__(self, samples: Iterator[Sample], supervisor: Supervisor | Fleet,
                 skip: int) -> None:
        self._samples = in_blocks(samples)
        self._supervisor = supervisor
        self._skip = skip
        self._chunk = Block.of([])
        self._alone = [0]
        self._next = 0  # index in the chunk of the next sample
        self._last: Sample | None = None  # the one given last
        self._failure: Exception | None = None
        self._ended = False
        self._informed: Any = None

    def __iter__(self) -> _ReadAhead:
        return self

    def __next__(self) -> Sample:
        if self._skip > 0:
            self._skip -= 1
            sample = next(self._samples, None)
            if sample is None:
                self._skip, self._ended = 0, True
                raise StopIteration
            return sample
        if self._next >= len(self._chunk):
            self._fill()
        chunk = self._chunk
        monitor = getattr(self._supervisor, "monitor", None)  # a vessel's fleet has none
        if monitor is not None and monitor is not self._informed:
            self._informed = monitor
            monitor.expect(chunk.times[self._next :], chunk.readings[self._next :])
        self._last = chunk.sample(self._next)
        self._next += 1
        return self._last

    def _fill(self) -> None:
        if self._failure is not None:
            failure, self._failure = self._failure, None
            raise failure
        if self._ended:
            raise StopIteration
        blocks: list[Block] = []
        read = 0
        try:
            while read < READ_AHEAD:
                block = self._samples.block(READ_AHEAD - read)
                if block is None:
                    break
                blocks.append(block)
                read += len(block)
        except Exception as error:  # raised again at the next read, after these samples
            self._failure = error
        if read < READ_AHEAD and self._failure is None:
            self._ended = True
        if not blocks:
            self._fill()
            return
        self._chunk, self._next = Block.joined(blocks), 0
        times = self._chunk.times
        #: The samples stepped alone (a problem, a time not finite), and the chunk's end.
        self._alone = sorted({*self._chunk.problems, *(
            k for k, time in enumerate(times) if not math.isfinite(time)), len(times)})
        if isinstance(self._supervisor, Fleet):  # split by thruster, each one's announced
            self._supervisor.expect(self._chunk.times, self._chunk.readings)
        self._informed = None

    def take_quiet(self, sample: Sample, room: int) -> tuple[list[float], Sample]:
        """Give the supervisor ``sample``, the one just read, and those after it in the
        chunk, at most ``room``, none with a problem or a time not finite; the times of
        those it took (none: step the sample as usual) and the last one."""
        first = self._next - 1
        if first < 0 or self._last is not sample:
            return [], sample
        chunk = self._chunk
        stop = min(len(chunk), first + room, first + quiet_room(self._supervisor),
                   self._alone[bisect_left(self._alone, first)])
        if stop <= first:
            return [], sample
        times = chunk.times
        taken = take_quiet(self._supervisor, times[first:stop], chunk.readings[first:stop])
        if not taken:
            return [], sample
        self._next = first + taken
        self._last = chunk.sample(first + taken - 1)
        return times[first : first + taken], self._last


def _carry_alarms(store: Store, supervisor: Supervisor | Fleet) -> None:
    """A new run in a used store: its alarm list goes on from the store's (ids stay unique)."""
    from dpfdi.supervisor.alarms import SNAPSHOT_VERSION, AlarmManager

    alarms = store.alarms()
    manager = AlarmManager.from_state({
        "version": SNAPSHOT_VERSION, "next_id": max((a.id for a in alarms), default=0) + 1,
        "alarms": [a.to_dict() for a in alarms],
    })
    supervisor.alarms = manager
    for member in getattr(supervisor, "supervisors", {}).values():
        member.alarms = manager


def _commit(
    store: Store, supervisor: Supervisor | Fleet, events: list[Event],
    signals: list[HistorianFrame],
    position: int, last_record: float, on_event: Callable[[Event], None] | None,
    prefix: str = "", checkpoint: bool = True, saved: dict[int, Any] | None = None,
) -> int:
    """Write the events, the alarms and the historian's frames, with the supervisor's
    checkpoint at ``position`` when asked for or when an operator's command was applied
    (a command is in no earlier checkpoint: a replay from one would undo it).

    ``saved`` holds the alarm records this run wrote (an alarm's record is immutable: a
    change is a new one), so that only those that changed are written again."""
    written = 0
    with store.transaction():
        commands = store.load_state(COMMANDS_KEY, []) or []
        now = supervisor.last_time if supervisor.last_time is not None else 0.0
        for command in commands:
            try:
                apply_command(supervisor, command, now)
            except DpfdiError as error:
                action = command.get("action", "acknowledgment")
                supervisor.emit(now, "warning", f"{action} not applied: {error}")
        if commands:
            store.save_state(COMMANDS_KEY, [])
        expire_shelves(supervisor, now)
        events = events + supervisor.drain()
        for event in events:
            if write_event(store, event, prefix) and on_event is not None:
                on_event(event)
            written += 1
        for alarm in supervisor.alarms.alarms():
            if saved is None or saved.get(alarm.id) is not alarm:
                store.save_alarm(alarm)
        if saved is not None:
            saved.update({alarm.id: alarm for alarm in supervisor.alarms.alarms()})
        for event in events:
            transition = event.data.get("transition")
            if event.kind == "alarm" and transition is not None:
                from dpfdi.supervisor.alarms import AlarmTransition

                store.record_transition(AlarmTransition.from_dict(transition),
                                        dedupe_key=prefix + event.key)
        store.record_frames(signals)
        if not (checkpoint or commands):
            return written
        store.save_state(CHECKPOINT_KEY, {
            "position": position,
            "last_record": last_record if math.isfinite(last_record) else None,
            "supervisor": supervisor.get_state(),
        }, time=supervisor.last_time)
    return written


def write_event(store: Store, event: Event, prefix: str = "") -> bool:
    """Write one event (and its verdict record); false when it was already written.

    ``prefix`` makes the keys of a store's second and later runs their own.
    """
    written = store.append_event(
        event.time, event.kind, event.source, event.message, sensor=event.sensor,
        data=event.data, dedupe_key=prefix + event.key,
    )
    if event.kind == "verdict":
        store.record_verdict(
            event.time, event.source, str(event.data.get("status")),
            faulty_group=event.data.get("faulty_group"),
            faulty_device=event.data.get("faulty_device"),
            fault_type=event.data.get("fault_type"), data=event.data,
            dedupe_key=prefix + event.key,
        )
    return written is not None
