"""What ``dpfdi run`` needs to watch a vessel's thrusters: names, models, the simulated vessel.

A vessel recording has each instrument once per thruster, its column prefixed by
the thruster's name and a dot (``T1.ia``, ``T2.n_r``); the thrusters come from
``--thrusters``, the configuration's ``[vessel]`` or, for ``sim:station --vessel``,
the simulated vessel's four.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from dpfdi.errors import ConfigError

__all__ = ["fleet_columns", "load_models", "thruster_names", "vessel_samples"]


def thruster_names(option: str | None, config: Any, vessel: bool) -> tuple[str, ...]:
    """The supervised thrusters, empty for a single system.

    >>> thruster_names("T1, T2", None, False)
    ('T1', 'T2')
    """
    if option is not None:
        names = tuple(name.strip() for name in option.split(",") if name.strip())
        if not names or len(set(names)) != len(names):
            raise ConfigError(f"--thrusters {option!r}: expected distinct names, e.g. T1,T2")
        return names
    if config is not None and config.vessel is not None:
        return tuple(config.vessel.thrusters)
    if vessel:
        from dpfdi.plant.layout import ThrusterLayout

        return ThrusterLayout().names
    return ()


def load_models(specs: list[str], names: tuple[str, ...]) -> dict[str, Any]:
    """Models by thruster from ``PATH`` (every thruster) or ``NAME=PATH`` options.

    The key ``""`` holds the model of every thruster not named; a missing key means
    no model (the supervisor identifies one from the stream's step test).
    """
    from dpfdi.identify import IdentifiedModel

    models: dict[str, Any] = {}
    for spec in specs:
        name, equals, path = spec.partition("=")
        if not (equals and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name)):
            key, path = "", spec
        elif name in names:
            key = name
        else:
            expected = f"one of {', '.join(names)}" if names else "no thruster names here"
            raise ConfigError(f"--model {spec!r}: unknown thruster {name!r}; expected {expected}")
        if key in models:
            raise ConfigError(f"--model {spec!r}: a second model for "
                              f"{key or 'every thruster'}")
        models[key] = IdentifiedModel.load(Path(path))
    return models


def fleet_columns(columns: Mapping[str, str], names: tuple[str, ...]) -> dict[str, str]:
    """Recording column → instrument, for every thruster (prefixed) or for one system.

    >>> fleet_columns({"ia": "ia"}, ("T1", "T2"))
    {'T1.ia': 'T1.ia', 'T2.ia': 'T2.ia'}
    """
    if not names:
        return dict(columns)
    return {f"{n}.{column}": f"{n}.{name}" for n in names for column, name in columns.items()}


def vessel_samples(
    duration: float, seed: int, faults: list[str], weather: str
) -> Callable[[str], Iterator[Any]]:
    """``sim:station`` of the four-thruster vessel, with faults ``T2.n:bias=0.05@600``."""

    def generate(profile: str) -> Iterator[Any]:
        from dpfdi.plant.environment import WEATHER_PRESETS
        from dpfdi.plant.layout import ThrusterLayout
        from dpfdi.plant.vessel import simulate_vessel
        from dpfdi.sensors import COLUMNS, measure_vessel, parse_thruster_faults
        from dpfdi.sources.stream import table_samples

        if profile != "station":
            raise ConfigError(f"--source sim:{profile}: the vessel keeps station; use sim:station")
        if weather not in WEATHER_PRESETS:
            raise ConfigError(f"--weather {weather!r}: expected one of "
                              f"{', '.join(WEATHER_PRESETS)}")
        by_thruster = parse_thruster_faults(faults, ThrusterLayout().names, COLUMNS[1:])
        yield from table_samples(measure_vessel(
            simulate_vessel(duration, weather, seed=seed), by_thruster,  # type: ignore[arg-type]
            seed=seed,
        ))

    return generate
