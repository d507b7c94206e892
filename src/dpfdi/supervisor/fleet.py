"""One supervisor process for a vessel's thrusters.

Each thruster has its own :class:`~dpfdi.supervisor.scheduler.Supervisor` (its
own model, tests and scheduler state); they share one alarm list so alarm ids
are unique on the vessel, and every event and alarm names its thruster (the
event's ``source``) and sensor. A recording of the vessel has one column per
thruster instrument, prefixed by the thruster's name: ``T1.ia``, ``T2.n_r``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from dpfdi.identify.model import IdentifiedModel
from dpfdi.supervisor.alarms import AlarmManager
from dpfdi.supervisor.events import Event
from dpfdi.supervisor.options import TrackingOptions
from dpfdi.supervisor.scheduler import PlantDescription, Supervisor, SupervisorOptions
from dpfdi.supervisor.validated import ValidatedSignal

__all__ = ["Fleet", "split_reading"]

#: Separator between a thruster's name and an instrument in column names.
SEPARATOR = "."


def split_reading(reading: Mapping[str, float], names: list[str]) -> dict[str, dict[str, float]]:
    """Readings by thruster, from prefixed columns.

    >>> split_reading({"T1.ia": 1.0, "T2.ia": 2.0, "time": 0.0}, ["T1", "T2"])
    {'T1': {'ia': 1.0}, 'T2': {'ia': 2.0}}
    """
    parts: dict[str, dict[str, float]] = {name: {} for name in names}
    for column, value in reading.items():
        name, dot, instrument = column.partition(SEPARATOR)
        if dot and name in parts:
            parts[name][instrument] = value
    return parts


@dataclass
class _Announced:
    """Samples announced by :meth:`Fleet.expect`: their times, readings and parts by
    thruster, the next one's position, and the monitor each thruster's parts went to."""

    times: list[float]
    readings: list[Mapping[str, float]]
    parts: list[dict[str, dict[str, float]]]
    position: int = 0
    informed: dict[str, Any] = field(default_factory=dict)


class Fleet:
    """The thrusters' supervisors behind the interface of one supervisor."""

    def __init__(self, supervisors: Mapping[str, Supervisor]) -> None:
        self.alarms = AlarmManager()
        self.supervisors = dict(supervisors)
        for supervisor in self.supervisors.values():
            supervisor.alarms = self.alarms
        self.options = SupervisorOptions(source="vessel")
        self.pending: list[Event] = []
        self.sequence = 0
        self._announced: _Announced | None = None

    @property
    def last_time(self) -> float | None:
        times = [s.last_time for s in self.supervisors.values() if s.last_time is not None]
        return max(times) if times else None

    @property
    def rejected(self) -> int:
        return sum(s.rejected for s in self.supervisors.values())

    @property
    def latest(self) -> list[ValidatedSignal]:
        return [
            ValidatedSignal(v.time, f"{name}{SEPARATOR}{v.variable}", v.value, v.quality, v.origin)
            for name, s in self.supervisors.items() for v in s.latest
        ]

    @classmethod
    def from_config(
        cls,
        config: PlantDescription,
        models: Mapping[str, IdentifiedModel | None],
        names: Sequence[str],
        *,
        confirmation_time: float = 60.0,
        tracking: bool | TrackingOptions | None = None,
    ) -> Fleet:
        """One supervisor per thruster ``names`` of a configured plant.

        ``models`` maps a thruster's name to its model; the key ``""`` serves every
        thruster not named, and a thruster without a model identifies one on line.
        """
        return cls({
            name: Supervisor.from_config(
                config, models.get(name, models.get("")), source=name,
                confirmation_time=confirmation_time, tracking=tracking, vessel=True)
            for name in names
        })

    def expect(self, times: Sequence[float], readings: Sequence[Mapping[str, float]]) -> None:
        """Announce the next samples a replay will step (their reading mappings, the very
        objects): each is split by thruster now, and every thruster's monitor is announced
        its parts (:meth:`Monitor.expect <dpfdi.supervisor.monitor.Monitor.expect>`, again
        to a monitor that is new at a later sample); the tests' numbers do not change."""
        names = list(self.supervisors)
        self._announced = _Announced(list(times), list(readings),
                                     [split_reading(r, names) for r in readings])

    def step(self, time: float, reading: Mapping[str, float]) -> None:
        parts = self._announced_parts(time, reading)
        if parts is None:
            parts = split_reading(reading, list(self.supervisors))
        for name, part in parts.items():
            self.supervisors[name].step(time, part)

    def _announced_parts(
        self, time: float, reading: Mapping[str, float]
    ) -> dict[str, dict[str, float]] | None:
        """The sample's announced parts by thruster; None when it is not the one announced
        (and then nothing announced is used again)."""
        announced = self._announced
        if announced is None:
            return None
        k = announced.position
        if k >= len(announced.times) or announced.readings[k] is not reading or (
            announced.times[k] != time
        ):
            self._announced = None
            return None
        announced.position += 1
        for name, member in self.supervisors.items():
            monitor = member.monitor
            if monitor is not None and monitor is not announced.informed.get(name):
                announced.informed[name] = monitor
                monitor.expect(announced.times[k:], [p[name] for p in announced.parts[k:]])
        return announced.parts[k]

    def update(self, time: float, reading: Mapping[str, float]) -> list[Event]:
        """Consume one sample of prefixed columns; the events it caused, in order."""
        self.step(time, reading)
        return self.drain()

    def tick(self, now: float) -> None:
        for supervisor in self.supervisors.values():
            supervisor.tick(now)

    def emit(self, time: float, kind: str, message: str, **extra: Any) -> None:
        self.sequence += 1
        sensor = extra.pop("sensor", None)
        self.pending.append(Event(time, kind, "vessel", message, sensor, extra, self.sequence))

    def drain(self) -> list[Event]:
        events = self.pending
        self.pending = []
        for supervisor in self.supervisors.values():
            events.extend(supervisor.drain())
        return sorted(events, key=lambda e: (e.time if math.isfinite(e.time) else 0.0,
                                             e.source, e.sequence))

    def acknowledge(self, alarm_id: int, *, operator: str, time: float, comment: str = "",
                    recorded: bool = False) -> None:
        source = self.alarms.get(alarm_id).source
        owner = self.supervisors.get(source)
        if owner is None:
            self.alarms.acknowledge(alarm_id, operator=operator, time=time, comment=comment)
            return
        owner.acknowledge(alarm_id, operator=operator, time=time, comment=comment,
                          recorded=recorded)

    def get_state(self) -> dict[str, Any]:
        """JSON-ready state of every supervisor and of the shared alarm list."""
        return {
            "alarms": self.alarms.get_state(),
            "sequence": self.sequence,
            "thrusters": {name: s.get_state() for name, s in self.supervisors.items()},
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state`."""
        self._announced = None
        self.alarms = AlarmManager.from_state(state["alarms"])
        self.sequence = int(state["sequence"])
        for name, saved in state["thrusters"].items():
            self.supervisors[name].set_state(saved)
            self.supervisors[name].alarms = self.alarms
