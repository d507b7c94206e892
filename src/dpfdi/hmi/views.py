"""What the operator pages show, read from the store: tiles, alarm rows, trends, journal.

Everything comes from the store file, so the station shows the same thing beside any
supervising process (or after it stopped). The rule matrix of a thruster is its last
verdict's, or, while it is still collecting evidence, all pairs consistent but those
whose tests alarmed since the last safe-condition check began.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

from dpfdi.application.commands import store_time
from dpfdi.store.sqlite import EventRecord, SignalSample, Store
from dpfdi.supervisor.alarms import STANDING_STATES, Alarm, AlarmState
from dpfdi.supervisor.historian import SENSOR_PREFIX

__all__ = ["Instrument", "Tile", "alarm_rows", "journal", "overview", "sources", "trend"]

#: The source of a vessel's shared records; its signals are prefixed ``T1.`` by thruster.
VESSEL = "vessel"

#: Phases in which a thruster is not simply supervising.
ABNORMAL_PHASES = {"fault-detected", "awaiting-repair"}

#: Sort keys of the alarm list.
PRIORITY_ORDER = {"high": 0, "medium": 1, "low": 2, "diagnostic": 3}
ALARM_SORTS = ("priority", "time", "state", "source", "sensor", "id")

#: The alarm list's sections: annunciated alarms, and those hidden from it.
HIDDEN_STATES = {AlarmState.SHELVED, AlarmState.SUPPRESSED, AlarmState.OUT_OF_SERVICE}


@dataclass(frozen=True)
class Instrument:
    """One instrument of a tile: its reading, its twin's, the validated value."""

    variable: str
    name: str
    unit: str
    value: float
    twin: str | None
    twin_value: float
    validated: float
    quality: str
    origin: str
    faulty: bool


@dataclass
class Tile:
    """One thruster on the overview."""

    source: str
    phase: str
    phase_since: float | None
    groups: list[str]
    matrix: list[list[int]]
    instruments: list[Instrument]
    fault: dict[str, Any] | None
    alarms: int
    notes: list[str] = field(default_factory=list)


def sources(store: Store) -> list[str]:
    """The supervised systems (thrusters) of the store, in order of appearance."""
    seen: dict[str, None] = {}
    for event in store.events(kind="state"):
        if event.source != VESSEL:
            seen.setdefault(event.source, None)
    return list(seen)


def _latest(store: Store, source: str, variables: Iterable[str],
            now: float) -> dict[str, SignalSample]:
    """The last historian sample of each of ``variables`` of ``source`` (the vessel's
    prefixed signals included), each read through the historian's key."""
    latest: dict[str, SignalSample] = {}
    for variable in variables:
        for where, name in ((source, variable), (VESSEL, f"{source}.{variable}")):
            samples = store.signals(source=where, variable=name, start=now - 2.0)
            if samples:
                latest[variable] = samples[-1]
                break
    return latest


def _matrix(events: Sequence[EventRecord], groups: list[str]) -> list[list[int]]:
    """The rule matrix now, from the events since the last restart of the tests."""
    index = {name: i for i, name in enumerate(groups)}
    size = len(groups)
    matrix = [[1] * size for _ in range(size)]
    for event in events:
        if event.kind == "state" and event.data.get("state") in ("safe-check", "adapting"):
            matrix = [[1] * size for _ in range(size)]
        elif event.kind == "verdict" and isinstance(event.data.get("matrix"), list):
            matrix = [list(map(int, row)) for row in event.data["matrix"]]
        elif event.kind == "evidence":
            evidence = event.data.get("evidence", {})
            if evidence.get("kind") == "pair":
                a, _, b = str(evidence.get("key", "")).partition("|")
                if a in index and b in index:
                    matrix[index[a]][index[b]] = matrix[index[b]][index[a]] = 0
    return matrix


def _fault(events: Sequence[EventRecord], phase: str) -> dict[str, Any] | None:
    """The isolated fault (device, type, size with interval), while it is pending."""
    if phase not in ABNORMAL_PHASES:
        return None
    fault: dict[str, Any] | None = None
    for event in events:
        if event.kind == "state" and event.data.get("state") == "safe-check":
            fault = None
        elif event.kind in ("verdict", "fault-estimate"):
            size = (event.data.get("fault_parameters") or {}).get("size") or {}
            fault = {
                "device": event.sensor or event.data.get("faulty_device"),
                "status": event.data.get("status", (fault or {}).get("status", "isolated")),
                "type": event.data.get("fault_type"),
                "size": size.get("value"), "low": size.get("low"), "high": size.get("high"),
                "message": event.message, "time": event.time,
            }
    return fault


def overview(store: Store, system: Any, units: dict[str, str]) -> list[Tile]:
    """One tile per thruster of the store (the configured system's groups and instruments)."""
    now = store_time(store)
    groups = [g.name for g in system.groups]
    variables: dict[str, tuple[str, ...]] = dict(system.variables)
    covered = {name for members in variables.values() for name in members}
    alone = [name for name in system.instruments if name not in covered]  # no validated value
    alarms = store.alarms()
    tiles = []
    for source in sources(store):
        events = store.events(source=source)
        states = [e for e in events if e.kind == "state"]
        phase = str(states[-1].data.get("state", "")) if states else "unknown"
        wanted = [*variables, *(SENSOR_PREFIX + name for name in system.instruments)]
        latest = _latest(store, source, wanted, now)
        fault = _fault(events, phase)
        if fault is not None:
            fault["unit"] = units.get(str(fault.get("device")), "")
        faulty = {fault["device"]} if fault and fault.get("device") else set()
        instruments = []
        for variable, members in variables.items():
            validated = latest.get(variable)
            for position, name in enumerate(members):
                twin = system.twins.get(name) or (members[1 - position] if len(members) == 2
                                                  else None)
                reading = latest.get(SENSOR_PREFIX + name)
                twin_reading = latest.get(SENSOR_PREFIX + twin) if twin else None
                instruments.append(Instrument(
                    variable, name, units.get(name, ""), _value(reading), twin,
                    _value(twin_reading), _value(validated),
                    validated.quality if validated else "no data",
                    validated.origin if validated else "", name in faulty))
        for name in alone:
            reading = latest.get(SENSOR_PREFIX + name)
            instruments.append(Instrument(
                "", name, units.get(name, ""), _value(reading), None, math.nan, math.nan,
                "not validated", "", name in faulty))
        count = sum(1 for a in alarms if a.source == source and a.state is not AlarmState.NORMAL)
        tiles.append(Tile(source, phase, states[-1].time if states else None, groups,
                          _matrix(events, groups), instruments, fault, count))
    return tiles


def _value(sample: SignalSample | None) -> float:
    return math.nan if sample is None or sample.value is None else float(sample.value)


def pair_names(groups: Sequence[str]) -> list[str]:
    """The residual pairs of the rule matrix, as the historian names them."""
    return [f"{a}|{b}" for a, b in combinations(groups, 2)]


def alarm_rows(
    alarms: Iterable[Alarm], *, sort: str = "priority", descending: bool = False,
    state: str | None = None, source: str | None = None, priority: str | None = None,
    sensor: str | None = None, show_normal: bool = False,
) -> tuple[list[Alarm], list[Alarm], list[Alarm]]:
    """The annunciated alarms, the hidden ones (shelved, suppressed, out of service), and
    (``show_normal``) those back to normal, each filtered and sorted."""
    def keep(alarm: Alarm) -> bool:
        return ((state is None or alarm.state.value == state)
                and (source is None or alarm.source == source)
                and (priority is None or alarm.priority.value == priority)
                and (sensor is None or alarm.sensor == sensor))

    def order(alarm: Alarm) -> tuple[Any, ...]:
        when = alarm.raised_at if alarm.raised_at is not None else alarm.updated_at
        keys = {"priority": (PRIORITY_ORDER.get(alarm.priority.value, 9), -when),
                "time": (when,), "state": (alarm.state.value,), "source": (alarm.source,),
                "sensor": (alarm.sensor or "",), "id": (alarm.id,)}
        return (*keys.get(sort, keys["priority"]), alarm.id)

    chosen = sorted((a for a in alarms if keep(a)), key=order, reverse=descending)
    active = [a for a in chosen if a.state in STANDING_STATES]
    hidden = [a for a in chosen if a.state in HIDDEN_STATES]
    normal = [a for a in chosen if a.state is AlarmState.NORMAL] if show_normal else []
    return active, hidden, normal


def trend(
    store: Store, source: str, variables: Sequence[str], window: float,
) -> tuple[dict[str, tuple[list[float], list[float]]], float]:
    """Time and value of each historian variable over the last ``window`` seconds, and now."""
    now = store_time(store)
    series: dict[str, tuple[list[float], list[float]]] = {}
    for variable in variables:
        samples = store.signals(source=source, variable=variable, start=now - window)
        if not samples:
            prefixed = store.signals(source=VESSEL, variable=f"{source}.{variable}",
                                     start=now - window)
            samples = prefixed
        series[variable] = ([s.time for s in samples],
                            [math.nan if s.value is None else float(s.value) for s in samples])
    return series, now


def journal(
    store: Store, *, since: float | None = None, until: float | None = None,
    source: str | None = None, sensor: str | None = None, kind: str | None = None,
    text: str | None = None, limit: int | None = None,
) -> list[EventRecord]:
    """Events by time, filtered; ``sensor`` also matches twin pairs that name it."""
    events = store.events(since=since, until=until, source=source, kind=kind)
    if sensor:
        events = [e for e in events if e.sensor and sensor in e.sensor.split("|")]
    if text:
        needle = text.lower()
        events = [e for e in events if needle in e.message.lower()]
    return events[-limit:] if limit else events
