"""The library's entry points: configure, simulate, identify, diagnose.

Each function takes the plant's configuration (:func:`load_config`; by default the DP
thruster of ``configs/thruster.toml``) and goes through the same code as the
command of the same name, so a script and ``dpfdi identify`` give the same model.
A recording is a table (``pandas.DataFrame``) with a ``time`` column and one column
per instrument as the configuration names them (``column``), or the path of a CSV
file in that schema. On-line supervision is :class:`dpfdi.Supervisor`.

>>> import dpfdi
>>> config = dpfdi.load_config()
>>> recording = dpfdi.simulate(config, duration=1.0, seed=1)
>>> list(recording.columns)
['time', 'sp_q', 'ia', 'ia_r', 'va', 'va_r', 'n', 'n_r']
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from dpfdi.configuration import PlantConfig, default_config
from dpfdi.configuration import load_config as _read_config
from dpfdi.diagnosis import Diagnosis, check_sampling
from dpfdi.errors import ConfigError, InputDataError
from dpfdi.identify.model import IdentifiedModel
from dpfdi.sensors.faults import Fault, parse_fault

if TYPE_CHECKING:
    from dpfdi.plant.inflow import Inflow
    from dpfdi.plant.response import Response

__all__ = ["Recording", "diagnose", "identify", "load_config", "recording_table", "simulate"]

#: A recording: a table, or the path of a CSV file.
Recording = pd.DataFrame | str | Path


def load_config(path: str | Path | None = None) -> PlantConfig:
    """Read and check a plant's configuration (TOML).

    Without a path, the DP thruster of the paper (``configs/thruster.toml``).

    Raises
    ------
    ConfigError
        One line naming the file, the field and what was expected.
    """
    return default_config() if path is None else _read_config(path)


def simulate(
    config: PlantConfig | None = None,
    *,
    profile: str | None = None,
    duration: float = 600.0,
    faults: Iterable[Fault | str] = (),
    seed: int = 0,
    sample_rate: float | None = None,
    inflow: Inflow | None = None,
) -> pd.DataFrame:
    """Simulate the configured plant and read it with its instruments.

    Parameters
    ----------
    config
        The plant (``[system] simulator`` says which simulation; default the thruster).
    profile
        The thruster's set-point profile: ``step``, ``ramp`` or ``station``
        (default ``step``); the pump has one profile.
    duration
        Seconds simulated.
    faults
        Sensor faults, as objects or in the ``--fault`` syntax ``ia_r:bias=200@120``.
    seed
        Seed of the instruments' noise (and of the station-keeping profile).
    sample_rate
        Samples per second (default: the configuration's).
    inflow
        The thruster's unmeasured inflow at the propeller (none by default).

    Returns
    -------
    pandas.DataFrame
        ``time`` and one column per instrument, named as the configuration's columns.
    """
    from dpfdi.sensors.instruments import Instrument, measure

    config = config or default_config()
    rate = sample_rate if sample_rate is not None else config.plant.sample_rate
    if duration <= 0 or rate <= 0:
        raise ConfigError("the duration and the sample rate must be positive")
    names = tuple(i.name for i in config.instruments)
    chosen = [f if isinstance(f, Fault) else parse_fault(f, names) for f in faults]
    simulator = config.plant.simulator
    run: Response[Any]
    if simulator == "thruster":
        from dpfdi.plant import make_profile
        from dpfdi.plant import simulate as simulate_thruster

        try:
            setpoints = make_profile(profile or "step", seed=seed)
        except ValueError as error:
            raise ConfigError(f"profile: {error}") from None
        run = simulate_thruster(setpoints, duration, sample_rate=rate, inflow=inflow)
    elif simulator == "pump":
        from dpfdi.plant.pump import simulate_pump

        if profile not in (None, "step"):
            raise ConfigError(f"profile {profile!r}: the pump has one profile, 'step'")
        if inflow is not None and inflow.active:
            raise ConfigError("an inflow is a thruster's: the pump has none")
        run = simulate_pump(duration, sample_rate=rate)
    else:
        raise ConfigError(f"the configuration of {config.plant.name!r} declares no simulator "
                          "([system] simulator = 'thruster' or 'pump')")
    instruments = [
        Instrument(i.name, i.signal or "", i.unit, noise=i.noise or 0.0, quantum=i.quantum,
                   offset=i.offset)
        for i in config.instruments
    ]
    table = measure(run, chosen, instruments=instruments, seed=seed)
    return table.rename(columns={i.name: i.column for i in config.instruments})


def recording_table(recording: Recording, config: PlantConfig) -> pd.DataFrame:
    """The recording checked and with its columns named as the instruments.

    A path is read and every cell checked (:func:`dpfdi.sources.read_recording`);
    a table must have the configuration's columns.

    Raises
    ------
    InputDataError
        Naming the file (or ``<table>``), the row and the column.
    """
    from dpfdi.sources import read_recording
    from dpfdi.sources.resample import resample

    required = config.columns()
    form = config.recording
    name = "<table>" if isinstance(recording, pd.DataFrame) else str(recording)
    if isinstance(recording, pd.DataFrame):
        if form.time not in recording.columns:  # a table may keep dpfdi's own time column
            required = ("time", *required[1:])
        missing = [c for c in required if c not in recording.columns]
        if missing:
            raise InputDataError(name, f"missing column {missing[0]!r}; expected the "
                                 f"columns {','.join(required)}")
        table = recording.rename(columns={form.time: "time"})
    else:
        table = read_recording(recording, required, delimiter=form.separator,
                               time_column=form.time, time_format=form.time_format)
    if form.resample:
        table = resample(table, config.plant.sample_rate, form.largest_gap, name, form.time)
    else:
        _check_uniform(table, name, form.time)
    return config.readings(table)


def _check_uniform(table: pd.DataFrame, source: str, time_column: str) -> None:
    """Refuse irregular sampling, which only ``[recording] resample`` puts on a grid."""
    import numpy as np

    steps = np.diff(table["time"].to_numpy(float))
    if len(steps) == 0:
        return
    typical = float(np.median(steps))
    off = np.flatnonzero(np.abs(steps - typical) > 0.1 * typical)
    if off.size:
        k = int(off[0])
        raise InputDataError(source, f"time step {steps[k]:g} s where the recording's is "
                             f"{typical:g} s; for irregular sampling set [recording] resample "
                             "= true (and largest_gap)", row=k + 3, column=time_column)


def identify(
    recording: Recording,
    config: PlantConfig | None = None,
    *,
    source: str | None = None,
) -> IdentifiedModel:
    """Identify every model function of the plant from a fault-free recording.

    ``source`` names the data in errors (default: the path, or ``<table>``).

    Raises
    ------
    InputDataError
        The recording is malformed or does not excite the model.
    """
    from dpfdi.identify.fit import identify as identify_model

    config = config or default_config()
    table = recording_table(recording, config)
    name = source or (str(recording) if not isinstance(recording, pd.DataFrame) else "<table>")
    return identify_model(table, config.system(), source=name,
                          smoother_width=config.identification.smoother_width)


def diagnose(
    recording: Recording,
    model: IdentifiedModel | str | Path,
    config: PlantConfig | None = None,
) -> Diagnosis:
    """Diagnose a recording with an identified model (or the path of its file).

    Raises
    ------
    InputDataError
        The recording is malformed or not sampled at the model's rate.
    ModelFileError
        The model cannot be read or belongs to another system.
    """
    from dpfdi.diagnosis import diagnose as diagnose_table

    config = config or default_config()
    if not isinstance(model, IdentifiedModel):
        path = str(model)
        model = IdentifiedModel.load(model)
        model.check_against(config.system(), path)
    table = recording_table(recording, config)
    name = str(recording) if not isinstance(recording, pd.DataFrame) else "<table>"
    check_sampling(table, model, name)
    return diagnose_table(table, model, system=config.system(), settings=config.detection())
