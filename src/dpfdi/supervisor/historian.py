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

import numpy as np
from numpy.typing import NDArray

from dpfdi.supervisor.bulk import validation_context
from dpfdi.supervisor.validated import validate

__all__ = ["SENSOR_PREFIX", "TEST_PREFIX", "HistorianFrame", "historian_frames", "taken_frames"]

FloatArray = NDArray[np.float64]

#: Variable prefix of an instrument's raw reading in the historian.
SENSOR_PREFIX = "sensor:"

#: Variable prefix of a residual test's statistic over its threshold.
TEST_PREFIX = "test:"


class HistorianFrame(NamedTuple):
    """A source's historian samples at one time, as the store keeps them: each variable's
    ``(name, quality, origin)`` and its value (NaN: missing)."""

    time: float
    source: str
    layout: tuple[tuple[str, str, str], ...]
    values: list[float]


def historian_frames(supervisor: Any, validated: bool = True) -> list[HistorianFrame]:
    """The historian's samples of the last sample, by source: the validated signals
    (unless not ``validated``), every instrument's reading and every test's level.

    ``supervisor`` is a :class:`~dpfdi.supervisor.scheduler.Supervisor` or a
    :class:`~dpfdi.supervisor.fleet.Fleet` (its validated signals under its own source,
    each thruster's readings and levels under the thruster's name).
    """
    source = supervisor.options.source
    parts: dict[float, tuple[list[tuple[str, str, str]], list[float]]] = {}
    for signal in supervisor.latest if validated else ():
        layout, values = parts.setdefault(signal.time, ([], []))
        layout.append((signal.variable, str(signal.quality), signal.origin))
        values.append(signal.value)
    members = getattr(supervisor, "supervisors", None)
    last = None if members is not None or not supervisor.history else supervisor.history[-1]
    if last is not None and last[0] == supervisor.last_time:
        layout, values = parts.setdefault(last[0], ([], []))
        layout.extend(_sensor_layout(supervisor.columns))
        values.extend([value if math.isfinite(value) else math.nan for value in last[1]])
        if supervisor.monitor is not None:
            tests, levels = _test_levels(supervisor.monitor, None)
            layout.extend(tests)
            values.extend(levels[:, 0].tolist())
    own = [HistorianFrame(time, source, tuple(layout), values)
           for time, (layout, values) in parts.items()]
    return own if members is None else own + [
        frame for member in members.values()
        for frame in historian_frames(member, validated=False)]


def taken_frames(supervisor: Any, count: int, offsets: Sequence[int]) -> list[HistorianFrame]:
    """The historian frames of some of the last ``count`` samples, all taken at once
    (:func:`~dpfdi.supervisor.bulk.take_quiet`): of each at ``offsets`` among them, what
    :func:`historian_frames` gave after it had they been stepped one by one — computed
    for all of them at once."""
    history, monitor = supervisor.history, supervisor.monitor
    picked = [history[len(history) - count + offset] for offset in offsets]
    times = [time for time, _ in picked]
    readings = np.array([values for _, values in picked], dtype=float).reshape(
        len(picked), len(supervisor.columns))
    tests, levels = _test_levels(monitor, [count - 1 - offset for offset in offsets])
    tail = tuple(_sensor_layout(supervisor.columns) + tests)
    rest = np.hstack([np.where(np.isfinite(readings), readings, np.nan), levels.T]).tolist()
    source = supervisor.options.source
    layouts: dict[tuple[tuple[str, str, str], ...], tuple[tuple[str, str, str], ...]] = {}
    frames = []
    for (head, values), time, others in zip(_validated(supervisor, times, readings), times,
                                            rest, strict=True):
        layout = layouts.get(head)
        if layout is None:
            layout = layouts[head] = head + tail
        frames.append(HistorianFrame(time, source, layout, values + others))
    return frames


def _validated(
    supervisor: Any, times: list[float], readings: FloatArray
) -> list[tuple[tuple[tuple[str, str, str], ...], list[float]]]:
    """The validated signals of each of these samples (readings by the supervisor's
    columns), as a layout and values. Where every instrument that may be healthy has a
    reading, they are its mean and the layout is the same: computed for all such samples
    at once; any other sample is validated alone."""
    variables, columns = supervisor.system.variables, supervisor.columns
    context = validation_context(supervisor, supervisor.monitor)
    unhealthy = context[0]
    index = {column: k for k, column in enumerate(columns)}
    candidates = [[index[s] for s in sensors if s not in unhealthy and s in index]
                  for sensors in variables.values()]
    used = sorted({k for ks in candidates for k in ks})
    plain = [False] * len(times)
    if all(candidates):
        mask = np.asarray(np.isfinite(readings[:, used]).all(axis=1))
        plain = [bool(mask[k]) for k in range(len(times))]
    means: list[list[float]] = []
    if any(plain):  # each as validate() sums them, in order
        sums = []
        for ks in candidates:
            total = readings[:, ks[0]]
            for k in ks[1:]:
                total = total + readings[:, k]
            sums.append(total / len(ks))
        means = np.column_stack(sums).tolist()
    template = None
    out: list[tuple[tuple[tuple[str, str, str], ...], list[float]]] = []
    for k, time in enumerate(times):
        if plain[k] and template is not None:
            out.append((template, means[k]))
            continue
        signals = validate(time, variables, dict(zip(columns, readings[k].tolist(),
                                                     strict=True)), *context)
        layout = tuple((s.variable, str(s.quality), s.origin) for s in signals)
        if plain[k]:
            template = layout
        out.append((layout, [s.value for s in signals]))
    return out


def _test_levels(
    monitor: Any, backs: list[int] | None
) -> tuple[list[tuple[str, str, str]], FloatArray]:
    """Every test's layout entry, and its statistic over its threshold after each of the
    samples ``backs`` before the last, all of them taken at once, or now (None): tests ×
    samples, NaN where not finite."""
    layout: list[tuple[str, str, str]] = []
    named = monitor.named_streams()
    streams = [stream for _, stream in named]
    if backs is None:  # one column: every stream's tests in order, as one array
        tables = [np.array([[level] for now in monitor.ahead.levels(streams)
                            for level in now.values()], dtype=float).reshape(-1, 1)]
    else:
        tables = monitor.ahead.level_table(streams, backs)
    for name, stream in named:
        quality = "alarm" if stream.alarm is not None else "good"
        for test in stream.ratios:
            variable = _VARIABLES.get((name, test))
            if variable is None:
                variable = _VARIABLES[name, test] = f"{TEST_PREFIX}{name}:{test}"
            layout.append((variable, quality, "test"))
    matrix = np.vstack(tables) if tables else np.zeros((0, 1 if backs is None else len(backs)))
    return layout, np.where(np.isfinite(matrix), matrix, np.nan)


def _sensor_layout(columns: tuple[str, ...]) -> list[tuple[str, str, str]]:
    found = _SENSORS.get(columns)
    if found is None:
        found = _SENSORS[columns] = [(SENSOR_PREFIX + c, "raw", "instrument") for c in columns]
    return found


#: Each test level's variable name, made once.
_VARIABLES: dict[tuple[str, str], str] = {}
#: The instruments' part of a layout, by the supervisor's columns.
_SENSORS: dict[tuple[str, ...], list[tuple[str, str, str]]] = {}
