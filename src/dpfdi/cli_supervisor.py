"""Command-line commands of the supervisor: run, events (the alarms: :mod:`dpfdi.cli_alarms`).

Kept apart from :mod:`dpfdi.cli` so each module stays one concept; registered on
the main application by :func:`register`.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from dpfdi.errors import ConfigError

__all__ = ["check_fault_times", "register", "supervised_system"]

console = Console()

#: Samples between two checkpoints of a run at a given speed without the operator station
#: (a minute at 10 Hz): a run killed replays at most that much; the store's readers still
#: see new records every second of wall clock (the runner's ``commit_period``). A replay as
#: fast as possible checkpoints by that clock alone: a run killed loses at most a second
#: of work, and a recording of an hour is not written into the store sixty times.
CHECKPOINT_EVERY = 600


def _load(config_path: Path | None) -> Any:
    from dpfdi.configuration import default_config, load_config

    return load_config(config_path) if config_path is not None else default_config()


def supervised_system(config: Any) -> Any:
    """The configuration's system (kept for callers of the former name)."""
    return config.system()


def _simulated(
    profile: str, duration: float, seed: int, faults: list[str], inflow: str = "none"
) -> Callable[[str], Iterator[Any]]:
    def generate(name: str) -> Iterator[Any]:
        from dpfdi.plant import make_profile, simulate
        from dpfdi.plant.inflow import Inflow
        from dpfdi.sensors import COLUMNS, measure, parse_fault
        from dpfdi.sources.stream import table_samples

        try:
            chosen = make_profile(name, seed=seed)
        except ValueError as error:
            raise ConfigError(f"--source sim:{name}: {error}") from None
        specs = [parse_fault(spec, COLUMNS[1:]) for spec in faults]
        run = simulate(chosen, duration, inflow=Inflow.level(inflow, seed=seed))
        yield from table_samples(measure(run, specs, seed=seed))

    return generate


def register(app: typer.Typer, user_errors: Callable[[Any], Any]) -> None:
    """Add the supervisor's commands to ``app``."""

    @app.command("run")
    @user_errors
    def run_command(
        source: Annotated[str, typer.Option(
            help="csv:PATH, parquet:PATH, sim:PROFILE or opcua:opc.tcp://HOST:PORT.")],
        db: Annotated[Path, typer.Option(help="SQLite store (created if missing).")],
        config: Annotated[Path | None, typer.Option(help="Configuration file (TOML).")] = None,
        model: Annotated[list[str] | None, typer.Option(
            help="Identified model (JSON); NAME=PATH for one thruster of a vessel.")] = None,
        speed: Annotated[str, typer.Option(help="max, realtime or a factor.")] = "max",
        json_events: Annotated[bool, typer.Option(help="Print each event as JSON.")] = False,
        duration: Annotated[float | None, typer.Option(
            help="Length of a sim: source [s] (default 600).")] = None,
        seed: Annotated[int | None, typer.Option(help="Seed of a sim: source (default 0).")] = None,
        fault: Annotated[list[str] | None, typer.Option(help="Fault of a sim: source.")] = None,
        confirmation: Annotated[float, typer.Option(help="Safe-start confirmation [s].")] = 60.0,
        signals: Annotated[
            Path | None, typer.Option(help="CSV of the validated signals at every sample.")
        ] = None,
        vessel: Annotated[bool, typer.Option(
            help="With sim:station: the DP vessel's four thrusters.")] = False,
        weather: Annotated[str | None, typer.Option(
            help="With --vessel: calm, moderate (default) or rough.")] = None,
        inflow: Annotated[str | None, typer.Option(
            help="With a single thruster's sim: source, the unmeasured inflow at the "
            "propeller: none (default), light, moderate or rough.")] = None,
        thrusters: Annotated[str | None, typer.Option(
            help="Thrusters watched together, e.g. T1,T2: columns T1.ia … "
            "(default: the configuration's [vessel]).")] = None,
        tracking: Annotated[bool | None, typer.Option(
            "--tracking/--no-tracking", help="On-line identification (default: the "
            "configuration's [tracking]; on for thrusters of a vessel).")] = None,
        hmi: Annotated[str | None, typer.Option(
            help="Serve the operator station from this process at HOST:PORT "
            "(e.g. 127.0.0.1:8080); it commits every second of data.")] = None,
        users: Annotated[Path | None, typer.Option(
            help="With --hmi: the users file (dpfdi hmi-user); else read-only.")] = None,
        new_run: Annotated[bool, typer.Option(
            "--new-run", help="Start a new run in a store that holds another input's run "
            "(its records are kept).")] = False,
        resume: Annotated[bool, typer.Option(
            "--resume", help="Continue the store's run with this input, though it differs "
            "from the recorded one.")] = False,
        publish: Annotated[str | None, typer.Option(
            help="With an opcua: source: serve the validated signals, the scheduler state "
            "and the alarms at opc.tcp://HOST:PORT.")] = None,
    ) -> None:
        """Run the FDI supervisor on a stream and record everything in the store.

        For a vessel (``--thrusters``, ``[vessel]`` or ``--vessel``) one supervisor per
        thruster runs in this process; events and alarms name the thruster. The store
        records its input (source file's path, size and head hash, configuration and
        models) and refuses to continue with another unless ``--resume`` or ``--new-run``.
        """
        from dpfdi.application.runner import run
        from dpfdi.cli_fleet import fleet_columns, load_models, thruster_names, vessel_samples
        from dpfdi.sources.stream import Samples, open_source
        from dpfdi.store.sqlite import Store
        from dpfdi.supervisor.fleet import Fleet
        from dpfdi.supervisor.scheduler import Supervisor

        plant = _load(config)
        live_duration = None  # an opcua: source runs until stopped, or --duration seconds
        if source.startswith("opcua:"):
            live_duration, duration = duration, None
        elif publish is not None:
            raise ConfigError("--publish: only with an opcua: source")
        chosen = _run_options(source, duration, seed, fault or [], weather, vessel,
                              confirmation, new_run, resume, inflow)
        duration, seed, weather = chosen["duration"], chosen["seed"], chosen["weather"]
        factor = _speed(speed)
        names = thruster_names(thrusters, plant, vessel)
        columns = fleet_columns({i.column: i.name for i in plant.instruments}, names)
        models = load_models(model or [], names)
        supervisor: Supervisor | Fleet = (
            Fleet.from_config(plant, models, names, confirmation_time=confirmation,
                              tracking=tracking)
            if names else
            Supervisor.from_config(plant, models.get(""), confirmation_time=confirmation,
                                   tracking=tracking)
        )
        if source.startswith("opcua:"):
            from dpfdi.opcua.cli import run_opcua

            line = run_opcua(source, supervisor, plant, names, db, config, publish,
                             live_duration, json_events, hmi=hmi, users=users)
            if not json_events:
                console.print(line, soft_wrap=True, highlight=False)
            return
        simulated = (vessel_samples(duration, seed, fault or [], weather) if vessel
                     else _simulated("", duration, seed, fault or [], chosen["inflow"]))
        raw = open_source(source, list(columns), simulated, plant.recording)

        # The readings by the instruments' names (the supervisor removes the known offsets).
        unchanged = all(column == name for column, name in columns.items())

        def renamed() -> Iterator[Any]:
            stream = raw()
            if unchanged:  # the recording names the instruments as the configuration does
                return stream
            if isinstance(stream, Samples):  # a recording read in blocks
                return stream.renamed(columns)
            return (sample._replace(reading={columns.get(k, k): v
                                             for k, v in sample.reading.items()})
                    for sample in stream)

        def show(event: Any) -> None:
            if json_events:
                sys.stdout.write(json.dumps(event.to_dict()) + "\n")
                sys.stdout.flush()

        from dpfdi.application.provenance import run_identity, source_identity

        identity = run_identity(source_identity(source, chosen["simulation"]), names, config,
                                model or [])
        if not source.startswith("sim:"):
            next(iter(raw()), None)  # a bad header is refused before the store is touched
        writer = _SignalWriter(signals) if signals is not None else None
        progress = None if json_events else _run_progress(source, chosen["duration"])
        from dpfdi.cli_hmi import LIVE_COMMIT_PERIOD, REPLAY_COMMIT_SAMPLES, station_beside

        with Store(db) as store, station_beside(db, config, users, hmi):
            try:
                summary = run(renamed, supervisor, store, speed=factor, on_event=show,
                              checkpoint_every=(CHECKPOINT_EVERY if factor is not None else
                                                REPLAY_COMMIT_SAMPLES if hmi else None),
                              commit_period=LIVE_COMMIT_PERIOD if hmi else 1.0,
                              on_progress=progress.update if progress else None,
                              on_sample=writer.write if writer is not None else None,
                              identity=identity, continuation=chosen["continuation"])
            finally:
                if writer is not None:
                    writer.close()
                if progress is not None:
                    progress.close()
        if not json_events:
            run_label = f"run {summary.run_number}: " if summary.run_number > 1 else ""
            console.print(
                f"{run_label}{summary.samples} samples (resumed after {summary.resumed_from}), "
                f"{_count(summary.events, 'event')}, "
                f"{_count(summary.rejected, 'rejected sample')}, "
                f"{_count(summary.problems, 'data warning')}; store {db}",
                soft_wrap=True, highlight=False,
            )

    @app.command("events")
    @user_errors
    def events_command(
        db: Annotated[Path, typer.Option(help="SQLite store.")],
        kind: Annotated[str | None, typer.Option(help="Only this kind of event.")] = None,
        since: Annotated[float | None, typer.Option(help="From this time [s].")] = None,
        limit: Annotated[int | None, typer.Option(help="At most this many.")] = None,
        as_json: Annotated[bool, typer.Option("--json", help="One JSON object per line.")] = False,
        wide: Annotated[bool, typer.Option(
            help="Full wall-clock times and every column, for a wide terminal.")] = False,
    ) -> None:
        """List the recorded events: stream time, UTC wall clock, kind, sensor, message."""
        from dpfdi.store.sqlite import Store
        from dpfdi.supervisor.events import KINDS

        if kind is not None and kind not in KINDS:
            raise ConfigError(f"--kind {kind!r}: expected one of {', '.join(KINDS)}")
        with Store(_existing(db)) as store:
            records = store.events(kind=kind, since=since, limit=limit)
            several = len(store.sources()) > 1
        if as_json:
            for record in records:
                sys.stdout.write(json.dumps(record.to_dict()) + "\n")
            return
        from dpfdi.tables import event_rows, print_rows

        suffix, headers, rows = event_rows(records, wide, several)
        print_rows(console, f"Events in {db}{suffix}", headers, rows)


class _SignalWriter:
    """Validated signals as CSV columns: ``VARIABLE``, ``VARIABLE.quality``, ``VARIABLE.origin``."""

    def __init__(self, path: Path) -> None:
        try:
            self._handle = open(path, "w", encoding="utf-8", newline="")
        except OSError as error:
            from dpfdi.errors import write_error

            raise write_error(path, error) from None
        self._writer: Any = None

    def write(self, time: float, signals: list[Any]) -> None:
        import csv

        if self._writer is None:
            self._writer = csv.writer(self._handle)
            header = ["time"]
            for s in signals:
                header += [s.variable, f"{s.variable}.quality", f"{s.variable}.origin"]
            self._writer.writerow(header)
        row: list[Any] = [f"{time:.10g}"]
        for s in signals:
            row += [f"{s.value:.10g}", s.quality, s.origin]
        self._writer.writerow(row)

    def close(self) -> None:
        self._handle.close()


#: Samples per second of a ``sim:`` source.
SIMULATION_RATE = 10.0


def _run_options(
    source: str, duration: float | None, seed: int | None, faults: list[str],
    weather: str | None, vessel: bool, confirmation: float, new_run: bool, resume: bool,
    inflow: str | None = None,
) -> dict[str, Any]:
    """Check ``run``'s options together, before any store is opened; the chosen values."""
    simulated = source.startswith("sim:")
    if not simulated:
        given = [name for name, value in (("--duration", duration), ("--seed", seed),
                                          ("--fault", faults or None)) if value is not None]
        if given:
            raise ConfigError(f"{', '.join(given)}: only for a sim: source; {source} is a "
                              "recording (inject a fault with `dpfdi simulate --fault`)")
    if weather is not None and not vessel:
        raise ConfigError("--weather: only with --vessel (the simulated DP vessel)")
    if inflow is not None:
        from dpfdi.plant.inflow import INFLOW_LEVELS

        if not simulated or vessel:
            raise ConfigError("--inflow: only with a single thruster's sim: source (a vessel's "
                              "thrusters get theirs from --weather)")
        if inflow not in INFLOW_LEVELS:
            raise ConfigError(f"--inflow {inflow!r}: expected one of {', '.join(INFLOW_LEVELS)}")
    if not (math.isfinite(confirmation) and confirmation >= 0):
        raise ConfigError(f"--confirmation {confirmation:g}: expected 0 or more seconds")
    if new_run and resume:
        raise ConfigError("--new-run and --resume exclude each other: choose one")
    length = 600.0 if duration is None else duration
    if simulated:
        if not (math.isfinite(length) and length > 0):
            raise ConfigError(f"--duration {length:g}: expected a positive number of seconds")
        if length * SIMULATION_RATE < 1:
            raise ConfigError(f"--duration {length:g}: no sample at {SIMULATION_RATE:g} Hz; "
                              f"expected at least {1 / SIMULATION_RATE:g} s")
        check_fault_times(faults, length, vessel)
    settings = {"duration": length, "seed": seed or 0, "faults": faults}
    if vessel:
        settings["weather"] = weather or "moderate"
    if inflow not in (None, "none"):
        settings["inflow"] = inflow
    return {
        "duration": length, "seed": seed or 0, "weather": weather or "moderate",
        "inflow": inflow or "none",
        "simulation": settings if simulated else None,
        "continuation": "new-run" if new_run else "resume" if resume else "auto",
    }


def check_fault_times(faults: list[str], duration: float, vessel: bool) -> None:
    """Refuse a fault that starts after the run's end: it would never be seen."""
    from dpfdi.sensors import parse_fault

    for spec in faults:
        text = spec.partition(".")[2] if vessel and "." in spec.partition(":")[0] else spec
        fault = parse_fault(text)
        if fault.start >= duration:
            raise ConfigError(f"fault {spec!r}: starts at {fault.start:g} s, after the run's "
                              f"end ({duration:g} s); give a longer --duration")


def _existing(db: Path) -> Path:
    if not db.exists():
        raise ConfigError(f"{db}: no such store; run `dpfdi run --db {db}` first")
    return db


def _speed(text: str) -> float | None:
    if text == "max":
        return None
    if text == "realtime":
        return 1.0
    try:
        factor = float(text)
    except ValueError:
        raise ConfigError(f"--speed {text!r}: expected max, realtime or a number") from None
    if factor <= 0:
        raise ConfigError(f"--speed {text!r}: the factor must be positive")
    return factor


def _count(number: int, noun: str) -> str:
    """``3 events``, ``1 event``."""
    return f"{number} {noun}{'' if number == 1 else 's'}"


def _run_progress(source: str, duration: float) -> Any:
    """A bar on a terminal, else a line on standard error every 5 s, with the total."""
    from dpfdi.progress import RunProgress

    total = _total_samples(source, duration)
    if console.is_terminal:
        return RunProgress(total, console)
    return RunProgress(total, Console(stderr=True), terminal=False)


def _total_samples(source: str, duration: float) -> int | None:
    """How many samples the source holds, if that is cheap to know."""
    kind, _, target = source.partition(":")
    try:
        if kind == "csv":
            with open(target, "rb") as handle:
                lines = sum(chunk.count(b"\n") for chunk in iter(lambda: handle.read(1 << 20), b""))
            return max(lines - 1, 0)
        if kind == "parquet":
            import pyarrow.parquet as parquet

            return int(parquet.ParquetFile(target).metadata.num_rows)
    except (OSError, ValueError):
        return None
    if kind == "sim":
        return int(round(duration * SIMULATION_RATE))
    return None

