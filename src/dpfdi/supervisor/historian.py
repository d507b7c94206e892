"""What the 1 Hz historian keeps besides the validated signals: readings and test levels.

The operator's trends show an instrument against its twin and its validated value, and
how close each consistency test is to alarming. Beside the validated signals the
historian therefore keeps, for each thruster, every instrument's raw reading
(variable ``sensor:NAME``, origin ``instrument``) and every residual test's statistic
as a fraction of its threshold (variable ``test:KIND:PAIR:TEST``, origin ``test``,
quality ``alarm`` once the residual has alarmed), with the thruster as the source.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

from dpfdi.supervisor.bulk import validation_context
from dpfdi.supervisor.validated import validate

__all__ = ["SENSOR_PREFIX", "TEST_PREFIX", "HistorianFrame", "historian_frames", "historian_rows",
           "taken_frames"]

#: Variable prefix of an instrument's raw reading in the historian.
SENSOR_PREFIX = "sensor:"

#: Variable prefix of a residual test's statistic over its threshold.
TEST_PREFIX = "test:"


class HistorianFrame(NamedTuple):
    """A source's historian samples at one time, as the store keeps them: each variable's
    ``(name, quality, origin)`` and its value (None: missing)."""

    time: float
    source: str
    layout: tuple[tuple[str, str, str], ...]
    values: list[float | None]

    def rows(self) -> list[tuple[Any, ...]]:
        """The samples ``(time, source, variable, value, quality, origin)``."""
        return [(self.time, self.source, name, value, quality, origin)
                for (name, quality, origin), value in zip(self.layout, self.values,
                                                          strict=True)]


def historian_frames(supervisor: Any, validated: bool = True) -> list[HistorianFrame]:
    """The historian's samples of the last sample, by source: the validated signals
    (unless not ``validated``), every instrument's reading and every test's level.

    ``supervisor`` is a :class:`~dpfdi.supervisor.scheduler.Supervisor` or a
    :class:`~dpfdi.supervisor.fleet.Fleet` (its validated signals under its own source,
    each thruster's readings and levels under the thruster's name).
    """
    members = getattr(supervisor, "supervisors", None)
    signals = supervisor.latest if validated else []
    if members is not None:
        return _frames(supervisor.options.source, signals) + [
            frame for member in members.values()
            for frame in historian_frames(member, validated=False)]
    last = supervisor.history[-1] if supervisor.history else None
    if last is None or last[0] != supervisor.last_time:
        return _frames(supervisor.options.source, signals)
    return _frames(supervisor.options.source, signals, supervisor, *last)


def taken_frames(supervisor: Any, count: int, offsets: Sequence[int]) -> list[HistorianFrame]:
    """The historian frames of some of the last ``count`` samples, all taken at once
    (:func:`~dpfdi.supervisor.bulk.take_quiet`): of each at ``offsets`` among them, what
    :func:`historian_frames` gave after it had they been stepped one by one."""
    history, monitor = supervisor.history, supervisor.monitor
    variables, columns = supervisor.system.variables, supervisor.columns
    context = validation_context(supervisor, monitor)
    frames = []
    for offset in offsets:
        time, readings = history[len(history) - count + offset]
        signals = validate(time, variables, dict(zip(columns, readings, strict=True)),
                           *context)
        frames += _frames(supervisor.options.source, signals, supervisor, time, readings,
                          count - 1 - offset)
    return frames


def _frames(source: str, signals: Sequence[Any], supervisor: Any = None, time: float = 0.0,
            readings: Sequence[float] = (), back: int = 0) -> list[HistorianFrame]:
    """The frames of these validated signals and, with a ``supervisor``, of its readings
    and levels at ``time`` (``back`` samples before its last)."""
    parts: dict[float, tuple[list[tuple[str, str, str]], list[float | None]]] = {}
    for signal in signals:
        layout, values = parts.setdefault(signal.time, ([], []))
        layout.append((signal.variable, signal.quality, signal.origin))
        values.append(signal.value)
    if supervisor is not None:
        layout, values = parts.setdefault(time, ([], []))
        _instruments(supervisor, layout, values, readings, back)
    return [HistorianFrame(time, source, tuple(layout), values)
            for time, (layout, values) in parts.items()]


def historian_rows(supervisor: Any) -> list[tuple[Any, ...]]:
    """Rows ``(time, source, variable, value, quality, origin)`` of the last sample: the
    instruments' readings and the tests' levels (:func:`historian_frames` without the
    validated signals)."""
    return [row for frame in historian_frames(supervisor, validated=False)
            for row in frame.rows()]


def _instruments(supervisor: Any, layout: list[tuple[str, str, str]],
                 values: list[float | None], readings: Sequence[float], back: int) -> None:
    """Each instrument's reading and each test's level, appended."""
    isfinite = math.isfinite
    layout.extend(_sensor_layout(supervisor.columns))
    values.extend([value if isfinite(value) else None for value in readings])
    monitor = supervisor.monitor
    if monitor is None:
        return
    for name, alarmed, ratios in monitor.levels(back):
        quality = "alarm" if alarmed else "good"
        for test, ratio in ratios.items():
            variable = _VARIABLES.get((name, test))
            if variable is None:
                variable = _VARIABLES[name, test] = f"{TEST_PREFIX}{name}:{test}"
            layout.append((variable, quality, "test"))
            values.append(float(ratio) if isfinite(ratio) else None)


def _sensor_layout(columns: tuple[str, ...]) -> list[tuple[str, str, str]]:
    found = _SENSORS.get(columns)
    if found is None:
        found = _SENSORS[columns] = [(SENSOR_PREFIX + c, "raw", "instrument") for c in columns]
    return found


#: Each test level's variable name, made once.
_VARIABLES: dict[tuple[str, str], str] = {}
#: The instruments' part of a layout, by the supervisor's columns.
_SENSORS: dict[tuple[str, ...], list[tuple[str, str, str]]] = {}
