"""Figures a DP engineer reads at a glance: a verdict, or a thruster's record in a store.

One figure, top to bottom: each variable's sensor with its twin; every residual
test's statistic as a fraction of its threshold (the largest of its mean, variance
and drift tests; 1 is the alarm) for each pair of groups and each pair of twins;
the rule matrix over time as a strip per pair of groups (green while the pair
agrees, red from its alarm on); the fault's onset, its detection and its isolation
marked on every panel. matplotlib draws it with the Agg backend, so no display is
needed.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dpfdi.errors import ConfigError

__all__ = ["FigureData", "diagnosis_figure_data", "save_figure", "store_figure_data"]

#: Statistics above this many thresholds are drawn at it (a latched test keeps growing).
CEILING = 5.0

#: Markers drawn on every panel, and their colours.
MARKER_COLOURS = {"fault onset": "tab:purple", "detected": "tab:orange", "isolated": "tab:red"}


@dataclass(frozen=True)
class FigureData:
    """What the figure shows; every series is on the common ``time`` axis [s].

    ``sensors`` holds each variable's instruments (``{"armature current": {"ia": …,
    "ia_r": …}}``), ``ratios`` each test's statistic over its threshold by name
    (``"MVa|MVa'"``, ``"twins ia|ia_r"``), ``strips`` each pair of groups' agreement
    (1 agrees, 0 not), ``markers`` the times of the fault's onset, detection, isolation.
    """

    title: str
    time: np.ndarray
    sensors: Mapping[str, Mapping[str, np.ndarray]]
    ratios: Mapping[str, np.ndarray]
    strips: Mapping[str, np.ndarray]
    markers: Mapping[str, float] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)


def save_figure(data: FigureData, path: Path) -> None:
    """Draw ``data`` and write it as a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not path.parent.is_dir():
        raise ConfigError(f"{path}: cannot write: the folder {path.parent} does not exist")
    rows = len(data.sensors) + 2
    heights = [1.0] * len(data.sensors) + [1.4, 0.25 * max(len(data.strips), 1) + 0.3]
    figure, axes = plt.subplots(rows, 1, sharex=True, figsize=(10, 1.7 * sum(heights) + 1.0),
                                gridspec_kw={"height_ratios": heights})
    axes = np.atleast_1d(axes)
    figure.suptitle(data.title, fontsize=11)
    for axis, (variable, readings) in zip(axes, data.sensors.items(), strict=False):
        for name, values in readings.items():
            axis.plot(data.time, values, linewidth=0.7, label=name)
        unit = next((data.units[n] for n in readings if data.units.get(n)), "")
        axis.set_ylabel(f"{variable}\n[{unit}]" if unit else variable, fontsize=8)
        axis.legend(loc="upper left", fontsize=7, ncol=len(readings), frameon=False)
    tests = axes[len(data.sensors)]
    top = max([1.5] + [float(np.nanmax(r)) for r in data.ratios.values() if np.isfinite(r).any()])
    ceiling = min(top * 1.05, CEILING)
    for name, ratio in data.ratios.items():
        style = "--" if name.startswith("twins") else "-"
        tests.plot(data.time, np.minimum(ratio, ceiling), style, linewidth=0.8, label=name)
    tests.axhline(1.0, color="black", linewidth=0.8)
    tests.set_ylabel("statistic /\nthreshold", fontsize=8)
    tests.set_ylim(0.0, ceiling * 1.02)
    tests.legend(loc="upper left", fontsize=6, ncol=4, frameon=False)
    strip = axes[-1]
    names = list(data.strips)
    if names:
        image = np.vstack([data.strips[n] for n in names])
        extent = (float(data.time[0]), float(data.time[-1]), len(names) - 0.5, -0.5)
        strip.imshow(image, aspect="auto", cmap="RdYlGn", vmin=0, vmax=1, extent=extent,
                     interpolation="nearest")
        strip.set_yticks(range(len(names)), names, fontsize=7)
    strip.set_ylabel("rule\nmatrix", fontsize=8)
    strip.set_xlabel("time [s]")
    lines = []
    for label, at in data.markers.items():
        for axis in axes:
            line = axis.axvline(at, color=MARKER_COLOURS.get(label, "grey"), linewidth=1.0,
                                linestyle=":" if label == "fault onset" else "-")
        line.set_label(f"{label} {at:.1f} s")
        lines.append(line)
    if lines:
        strip.legend(handles=lines, loc="upper left", bbox_to_anchor=(0.0, -0.35), ncol=3,
                     fontsize=8, frameon=False)
    figure.tight_layout()
    try:
        figure.savefig(path, dpi=110)
    except OSError as error:
        raise ConfigError(f"{path}: cannot write: {error.strerror or error}") from None
    finally:
        plt.close(figure)


def _variables(system: Any) -> dict[str, tuple[str, ...]]:
    """Each variable's instruments (a lone instrument is its own variable)."""
    variables = {name.replace("_", " "): tuple(members)
                 for name, members in dict(system.variables).items()}
    seen = {m for members in variables.values() for m in members}
    for device in system.instruments:
        if device not in seen:
            variables[device] = (device,)
    return variables


def diagnosis_figure_data(
    table: Any, model: Any, system: Any, diagnosis: Any, settings: Any = None,
    units: Mapping[str, str] | None = None, title: str = "",
) -> FigureData:
    """The figure of ``diagnose``'s verdict on ``table`` (the same tests, again).

    Under an unmeasured load the pairs of different functions are not tested: their
    strips follow the verdict's rule matrix from the isolation on.
    """
    from itertools import combinations

    from dpfdi.detect.settings import DetectionSettings
    from dpfdi.diagnosis import _gather
    from dpfdi.rules.twin_sets import twin_sets

    settings = settings or DetectionSettings()
    sets = twin_sets(system) if settings.unmeasured_load else None
    evidence = _gather(table, model, system, settings, sets)
    time = np.asarray(evidence.time, dtype=float)
    names = [g.name for g in system.groups]
    ratios: dict[str, np.ndarray] = {}
    strips: dict[str, np.ndarray] = {}
    for i, j in combinations(range(len(names)), 2):
        label = f"{names[i]}|{names[j]}"
        verdict = evidence.pairs.get((i, j))
        if verdict is not None:
            ratios[label] = np.max(np.vstack(list(verdict.ratios.values())), axis=0)
            strips[label] = _agreement(len(time), verdict.alarm_index)
            continue
        parted = None
        if diagnosis.isolated_at is not None and not diagnosis.matrix[i][j]:
            parted = int(np.searchsorted(time, diagnosis.isolated_at))
        strips[label] = _agreement(len(time), parted)
    for device, verdict in evidence.twins.items():
        twin = system.twins[device]
        if f"twins {twin}|{device}" not in ratios:
            ratios[f"twins {device}|{twin}"] = np.max(
                np.vstack(list(verdict.ratios.values())), axis=0)
    sensors = {variable: {d: table[d].to_numpy(float) for d in members if d in table}
               for variable, members in _variables(system).items()}
    markers: dict[str, float] = {}
    if diagnosis.fault is not None and diagnosis.fault.since is not None:
        markers["fault onset"] = float(diagnosis.fault.since)
    if diagnosis.detected_at is not None:
        markers["detected"] = float(diagnosis.detected_at)
    if diagnosis.isolated_at is not None:
        markers["isolated"] = float(diagnosis.isolated_at)
    verdict_text = diagnosis.status if diagnosis.faulty_device is None else (
        f"{diagnosis.status}: {diagnosis.faulty_device}")
    return FigureData(title or f"dpfdi diagnose — {verdict_text}", time,
                      {k: v for k, v in sensors.items() if v}, ratios, strips, markers,
                      dict(units or {}))


def _agreement(samples: int, alarm: int | None) -> np.ndarray:
    strip = np.ones(samples)
    if alarm is not None:
        strip[alarm:] = 0.0
    return strip


_SINCE = re.compile(r"since t = (-?[\d.]+) s")


def store_figure_data(
    store: Any, system: Any, source: str | None, units: Mapping[str, str] | None = None
) -> FigureData:
    """The figure of one thruster (``source``) from a store's 1 Hz historian and events."""
    from dpfdi.supervisor.historian import SENSOR_PREFIX, TEST_PREFIX

    sources = sorted({s.source for s in store.signals()})
    if not sources:
        raise ConfigError(f"{store.path}: the historian holds no signals to plot")
    if source is None:
        if len(sources) > 1:
            raise ConfigError(f"{store.path} holds the thrusters {', '.join(sources)}: "
                              "name one with --thruster")
        source = sources[0]
    elif source not in sources:
        raise ConfigError(f"--thruster {source!r}: the store holds {', '.join(sources)}")
    samples = store.signals(source=source)
    time = np.array(sorted({s.time for s in samples}), dtype=float)
    position = {t: k for k, t in enumerate(time)}
    series: dict[str, np.ndarray] = {}
    alarmed: dict[str, float] = {}
    for s in samples:
        values = series.setdefault(s.variable, np.full(len(time), np.nan))
        values[position[s.time]] = s.value
        if s.variable.startswith(TEST_PREFIX) and s.quality == "alarm":
            name = s.variable[len(TEST_PREFIX):].rsplit(":", 1)[0]
            alarmed[name] = min(alarmed.get(name, np.inf), s.time)
    ratios: dict[str, np.ndarray] = {}
    for variable, values in series.items():
        if variable.startswith(TEST_PREFIX):
            name = variable[len(TEST_PREFIX):].rsplit(":", 1)[0]
            label = name.removeprefix("pair:").replace("twins:", "twins ")
            ratios[label] = np.fmax(ratios.get(label, np.full(len(time), np.nan)), values)
    strips = {}
    for name in sorted({v[len(TEST_PREFIX):].rsplit(":", 1)[0] for v in series
                        if v.startswith(TEST_PREFIX + "pair:")}):
        at = alarmed.get(name)
        strip = np.ones(len(time))
        if at is not None:
            strip[time >= at] = 0.0
        strips[name.removeprefix("pair:")] = strip
    sensors = {
        variable: {d: series[SENSOR_PREFIX + d] for d in members if SENSOR_PREFIX + d in series}
        for variable, members in _variables(system).items()
    }
    markers = _event_markers(store.events(source=source))
    return FigureData(f"dpfdi — {source} in {Path(store.path).name}", time,
                      {k: v for k, v in sensors.items() if v}, ratios, strips, markers,
                      dict(units or {}))


def _event_markers(events: Sequence[Any]) -> dict[str, float]:
    """Fault onset, detection and isolation of the first fault the events tell of."""
    markers: dict[str, float] = {}
    for event in events:
        if event.kind == "state" and "→ fault-detected" in event.message:
            markers.setdefault("detected", event.time)
        if event.kind == "verdict" and "detected" in markers:
            markers.setdefault("isolated", event.time)
            found = _SINCE.search(event.message)
            if found:
                markers.setdefault("fault onset", float(found.group(1)))
            break
    return markers
