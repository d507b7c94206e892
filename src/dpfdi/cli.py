"""The ``dpfdi`` command-line tool: simulate, identify, diagnose, demo.

Every user error (bad data, bad model file, bad option) prints one line on
standard error and exits with status 2.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypeVar

import typer
from rich.console import Console

from dpfdi.cli_alarms import register as register_alarms
from dpfdi.cli_config import config_app
from dpfdi.cli_hmi import register as register_hmi
from dpfdi.cli_plot import register as register_plot
from dpfdi.cli_supervisor import register as register_supervisor
from dpfdi.errors import ConfigError, DpfdiError, write_error
from dpfdi.opcua.cli import register as register_opcua

if TYPE_CHECKING:
    from dpfdi.plant.inflow import Inflow

__all__ = ["app", "main"]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Sensor fault detection and isolation for DP thrusters (Ferreiro, Haro & Calvo).",
    # Help texts are shown as written: brackets ([s], [vessel]) and colons (sim:station:)
    # are text, not rich markup or emoji codes.
    rich_markup_mode=None,
)
console = Console()
errors = Console(stderr=True)

F = TypeVar("F", bound=Callable[..., Any])


def _show_version(value: bool) -> None:
    if value:
        from dpfdi import __version__

        console.print(f"dpfdi {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[bool, typer.Option(
        "--version", callback=_show_version, is_eager=True,
        help="Print dpfdi's version and exit.")] = False,
) -> None:
    """Sensor fault detection and isolation for DP thrusters (Ferreiro, Haro & Calvo)."""


def _user_errors(command: F) -> F:
    """Turn dpfdi's input errors into one line on stderr and exit status 2."""

    @wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except DpfdiError as error:
            errors.print(f"error: {error}", markup=False, highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper  # type: ignore[return-value]


@app.command()
@_user_errors
def simulate(
    out: Annotated[Path, typer.Option(help="CSV file to write.")],
    profile: Annotated[str, typer.Option(help="Profile: step, ramp or station.")] = "step",
    duration: Annotated[float, typer.Option(help="Length of the run [s].")] = 600.0,
    seed: Annotated[int, typer.Option(help="Seed of the noise and of the station profile.")] = 0,
    fault: Annotated[
        list[str] | None,
        typer.Option(help="Sensor fault SENSOR:TYPE[=VALUE]@START[-END], repeatable."),
    ] = None,
    rate: Annotated[float, typer.Option(help="Sample rate [Hz].")] = 10.0,
    vessel: Annotated[
        bool, typer.Option(help="The DP vessel with four thrusters in station keeping.")
    ] = False,
    weather: Annotated[str | None, typer.Option(
        help="With --vessel: calm, moderate (default) or rough.")] = None,
    inflow: Annotated[
        str,
        typer.Option(
            help="Unmeasured inflow at the propeller (single thruster): none, light, "
            "moderate or rough (current 0.5 m/s, variation peak 0.3 m/s)."
        ),
    ] = "none",
    current: Annotated[
        float | None, typer.Option(help="Inflow current [m/s], overrides the level's.")
    ] = None,
    inflow_peak: Annotated[
        float | None,
        typer.Option(help="Peak of the inflow's variation [m/s], overrides the level's."),
    ] = None,
    inflow_seed: Annotated[
        int | None, typer.Option(help="Seed of the inflow (default: --seed).")
    ] = None,
    config: Annotated[Path | None, typer.Option(
        help="Configuration file (TOML) of the plant (default: the DP thruster).")] = None,
) -> None:
    """Simulate the plant (or the DP vessel) with duplicated instruments; write a CSV.

    ``--inflow`` adds an advance speed no instrument measures (current, vessel motion,
    waves): off by default, as in a step test at the quay.

    With ``--vessel`` the columns are prefixed by thruster, ``T1.ia`` …, and a fault names
    its thruster: ``--fault T2.n:bias=0.05@600``.
    """
    from dpfdi.api import load_config
    from dpfdi.api import simulate as simulate_plant
    from dpfdi.sources import write_recording

    plant = load_config(config)
    if duration <= 0 or rate <= 0:
        raise ConfigError("--duration and --rate must be positive")
    if duration * rate < 1:
        raise ConfigError(f"--duration {duration:g}: no sample at {rate:g} Hz; expected at "
                          f"least {1 / rate:g} s")
    from dpfdi.cli_supervisor import check_fault_times

    check_fault_times(fault or [], duration, vessel)
    if weather is not None and not vessel:
        raise ConfigError("--weather: only with --vessel (the simulated DP vessel)")
    if vessel:
        _simulate_vessel(out, duration, seed, fault or [], rate, weather or "moderate")
        return
    inflow_draw = seed if inflow_seed is None else inflow_seed
    disturbance = _inflow(inflow, current, inflow_peak, inflow_draw)
    table = simulate_plant(plant, profile=profile, duration=duration, faults=fault or [],
                           seed=seed, sample_rate=rate, inflow=disturbance)
    try:
        write_recording(table, out)
    except OSError as error:
        raise write_error(out, error) from None
    console.print(f"wrote {len(table)} samples ({duration:g} s at {rate:g} Hz) to {out}")


def _inflow(level: str, current: float | None, peak: float | None, seed: int) -> Inflow:
    from dataclasses import replace

    from dpfdi.plant.inflow import Inflow

    chosen = Inflow.level(level, seed=seed)
    if current is not None:
        chosen = replace(chosen, current=current)
    if peak is not None:
        chosen = replace(chosen, peak=peak)
    return chosen


def _simulate_vessel(
    out: Path, duration: float, seed: int, faults: list[str], rate: float, weather: str
) -> None:
    from dpfdi.plant.environment import WEATHER_PRESETS
    from dpfdi.plant.layout import ThrusterLayout
    from dpfdi.plant.vessel import simulate_vessel
    from dpfdi.sensors import COLUMNS, measure_vessel, parse_thruster_faults
    from dpfdi.sources import write_recording

    if weather not in WEATHER_PRESETS:
        raise ConfigError(f"--weather {weather!r}: expected one of {', '.join(WEATHER_PRESETS)}")
    by_thruster = parse_thruster_faults(faults, ThrusterLayout().names, COLUMNS[1:])
    run = simulate_vessel(duration, weather, sample_rate=rate, seed=seed)
    table = measure_vessel(run, by_thruster, seed=seed)  # type: ignore[arg-type]
    try:
        write_recording(table, out)
    except OSError as error:
        raise write_error(out, error) from None
    console.print(f"wrote {len(table)} samples of 4 thrusters ({duration:g} s, {weather}) to {out}")


@app.command()
@_user_errors
def identify(
    data: Annotated[Path, typer.Argument(help="Fault-free step-test recording (CSV).")],
    out: Annotated[Path, typer.Option(help="Model file to write (JSON).")],
    config: Annotated[Path | None, typer.Option(
        help="Configuration file (TOML) of the plant (default: the DP thruster).")] = None,
    thruster: Annotated[str | None, typer.Option(
        help="In a vessel's recording, the thruster whose columns (T3.ia …) to use.")] = None,
) -> None:
    """Identify every model function by least squares from a fault-free step test."""
    from dpfdi.api import identify as identify_model
    from dpfdi.api import load_config

    plant = load_config(config)
    recording: Any = data if thruster is None else _thruster_table(data, plant, thruster)
    if thruster is None:
        _refuse_a_vessel_recording(data, plant)
    model = identify_model(recording, plant, source=f"{data}" + (
        f" ({thruster})" if thruster else ""))
    try:
        model.save(out)
    except OSError as error:
        raise write_error(out, error) from None
    from dpfdi.report import print_model

    print_model(console, model)
    console.print(f"model written to {out}", soft_wrap=True, highlight=False)


def _header(path: Path) -> list[str]:
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            return [cell.strip() for cell in handle.readline().split(",")]
    except (OSError, UnicodeDecodeError):
        return []  # read_recording says what is wrong with the file


def _prefixes(header: list[str]) -> list[str]:
    return sorted({c.split(".", 1)[0] for c in header if "." in c})


def _refuse_a_vessel_recording(path: Path, plant: Any) -> None:
    """A recording of several thrusters needs ``--thruster``; say so instead of a column."""
    header = _header(path)
    names = _prefixes(header)
    if names and not set(plant.columns()[1:]) & set(header):
        raise ConfigError(f"{path}: a recording of the thrusters {', '.join(names)} (columns "
                          f"{names[0]}.{plant.columns()[1]} …); name one with --thruster")


def _thruster_table(path: Path, plant: Any, thruster: str) -> Any:
    """One thruster's columns of a vessel's recording, named as the configuration's."""
    from dpfdi.sources import read_recording

    names = _prefixes(_header(path))
    if names and thruster not in names:
        raise ConfigError(f"--thruster {thruster!r}: {path} holds {', '.join(names)}")
    columns = plant.columns()
    prefixed = [columns[0], *(f"{thruster}.{c}" for c in columns[1:])]
    table = read_recording(path, prefixed)[prefixed]
    return table.rename(columns=dict(zip(prefixed, columns, strict=True)))


@app.command()
@_user_errors
def diagnose(
    data: Annotated[Path, typer.Argument(help="Recording to diagnose (CSV).")],
    model: Annotated[Path, typer.Option(help="Identified model (JSON).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    config: Annotated[Path | None, typer.Option(
        help="Configuration file (TOML) of the plant (default: the DP thruster).")] = None,
    plot: Annotated[Path | None, typer.Option(
        help="Also draw the verdict (sensors, test levels, rule matrix) to this PNG.")] = None,
) -> None:
    """Diagnose a recording: rule matrix, faulty group, faulty device, detection time."""
    from dpfdi.api import diagnose as run_diagnosis
    from dpfdi.api import load_config
    from dpfdi.report import print_diagnosis

    plant = load_config(config)
    verdict = run_diagnosis(data, model, plant)
    if plot is not None:
        _plot_verdict(data, model, plant, verdict, plot)
    if as_json:
        sys.stdout.write(json.dumps(verdict.to_dict()) + "\n")
    else:
        print_diagnosis(console, verdict)
        if plot is not None:
            console.print(f"figure written to {plot}", highlight=False, soft_wrap=True)


def _plot_verdict(data: Path, model: Path, plant: Any, verdict: Any, out: Path) -> None:
    """The figure of a verdict (:mod:`dpfdi.plotting`)."""
    from dpfdi.api import recording_table
    from dpfdi.identify import IdentifiedModel
    from dpfdi.plotting import diagnosis_figure_data, save_figure

    figure = diagnosis_figure_data(
        recording_table(data, plant), IdentifiedModel.load(model), plant.system(), verdict,
        plant.detection(), {i.name: i.unit for i in plant.instruments},
        title=f"dpfdi diagnose {data.name} — {verdict.status}"
        + (f": {verdict.faulty_device}" if verdict.faulty_device else ""))
    save_figure(figure, out)


@app.command()
@_user_errors
def demo(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    seed: Annotated[int, typer.Option(help="Noise seed.")] = 0,
) -> None:
    """The paper's scenario: step test, identification, a shift on I'a, Table II."""
    from dpfdi.report import print_demo
    from dpfdi.scenario import run_scenario

    result = run_scenario(seed=seed)
    if as_json:
        sys.stdout.write(json.dumps(result.diagnosis.to_dict()) + "\n")
    else:
        print_demo(console, result)


@app.command()
@_user_errors
def isolability(
    config: Annotated[Path | None, typer.Option(help="Configuration file (TOML).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Which single sensor faults the groups can detect and isolate, and why not."""
    from dpfdi.api import load_config
    from dpfdi.report import print_isolability
    from dpfdi.rules.isolability import isolability as report_isolability

    plant = load_config(config)
    names = [i.name for i in plant.instruments]
    report = report_isolability(plant.system(), names)
    if as_json:
        sys.stdout.write(json.dumps([entry.to_dict() for entry in report]) + "\n")
    else:
        print_isolability(console, report)


register_supervisor(app, _user_errors)
register_alarms(app, _user_errors)
register_plot(app, _user_errors)
register_opcua(app, _user_errors)
register_hmi(app, _user_errors)
app.add_typer(config_app, name="config")


def main() -> None:
    """Entry point of the ``dpfdi`` script."""
    app()
