"""``dpfdi config``: write an example configuration, check one.

A thin edge: the commands parse their arguments, call :mod:`dpfdi.configuration`
and print. Every user error prints one line ``error: ...`` on standard error and
exits with status 2, as the rest of the command-line tool does.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from dpfdi.configs import EXAMPLES
from dpfdi.errors import ConfigError, DpfdiError

if TYPE_CHECKING:
    from dpfdi.configuration import PlantConfig


__all__ = ["config_app", "summary_lines"]

config_app = typer.Typer(
    no_args_is_help=True,
    help="Plant configuration files: write an example to edit (init), validate one (check).",
    rich_markup_mode=None,
)


def _fail(error: DpfdiError) -> typer.Exit:
    typer.echo(f"error: {error}", err=True)
    return typer.Exit(2)


@config_app.command()
def init(
    file: Annotated[Path, typer.Argument(help="Configuration file to write (TOML).")],
    example: Annotated[
        str, typer.Option(help=f"Which shipped configuration: {', '.join(EXAMPLES)}.")
    ] = "thruster",
    force: Annotated[bool, typer.Option(help="Overwrite an existing file.")] = False,
) -> None:
    """Write a shipped, commented configuration for editing."""
    from dpfdi.configuration import example_text

    try:
        if example not in EXAMPLES:
            raise ConfigError(f"--example: unknown {example!r}; expected one of "
                              f"{', '.join(EXAMPLES)}")
        if file.exists() and not force:
            raise ConfigError(f"{file}: already exists; use --force to overwrite it")
        try:
            file.write_text(example_text(example), encoding="utf-8")
        except OSError as error:
            raise ConfigError(f"{file}: cannot write: {error.strerror or error}") from None
    except DpfdiError as error:
        raise _fail(error) from None
    typer.echo(f"wrote the {example} configuration to {file}; check it with "
               f"`dpfdi config check {file}`")


@config_app.command()
def check(
    file: Annotated[Path, typer.Argument(help="Configuration file to check (TOML).")],
) -> None:
    """Validate a configuration and summarise what it describes."""
    from dpfdi.configuration import load_config

    try:
        config = load_config(file)
        lines = summary_lines(config)
    except DpfdiError as error:
        raise _fail(error) from None
    typer.echo(f"{file}: valid")
    for line in lines:
        typer.echo(line)


def summary_lines(config: PlantConfig) -> list[str]:
    """The summary ``dpfdi config check`` prints, one line per item.

    Further reports on a configuration (such as its isolability) are added here.

    >>> from dpfdi.configuration import example_config
    >>> for line in summary_lines(example_config("pump")):  # doctest: +ELLIPSIS
    ...     print(line[:88].rstrip())
    system: centrifugal pump, 10 Hz
    instruments (6): i, u, q, p, t1, t2
    functions (2): electrical (expression in r), hydraulic (expression in a, b, c)
    groups (3): P_el: electrical(i, u), P_hyd1: hydraulic(q, p, t1), P_hyd2: hydraulic(q, p,
    twins (1): t1 = t2
    detection: one false alarm per 90 days, horizon 120 s
    isolability of single sensor faults:
      i: group only — P_el is isolated, but it also reads u and i has no twin to tell them a
      u: group only — P_el is isolated, but it also reads i and u has no twin to tell them a
      q: detectable, not isolable — read by P_hyd1, P_hyd2: a fault disturbs all of them at
      p: detectable, not isolable — read by P_hyd1, P_hyd2: a fault disturbs all of them at
      t1: isolable — the pattern of P_hyd1, then the comparison with its twin t2
      t2: isolable — the pattern of P_hyd2, then the comparison with its twin t1
    """
    functions = []
    for name, function in config.functions.items():
        if function.builtin is not None:
            functions.append(f"{name} ({function.builtin})")
        else:
            functions.append(f"{name} (expression in {', '.join(function.parameters or ())})")
    groups = [f"{g.name}: {g.function}({', '.join(g.sensors.values())})" for g in config.groups]
    twins = sorted({tuple(sorted((i.name, i.twin))) for i in config.instruments if i.twin})
    target = config.target
    if target.false_alarms_per_day is not None:
        goal = f"one false alarm per {1.0 / target.false_alarms_per_day:.3g} days"
    else:
        goal = f"ARL0 of {target.arl0:.3g} samples per test"
    return [
        f"system: {config.plant.name}, {config.plant.sample_rate:g} Hz",
        f"instruments ({len(config.instruments)}): "
        + ", ".join(i.name for i in config.instruments),
        f"functions ({len(functions)}): " + ", ".join(functions),
        f"groups ({len(groups)}): " + ", ".join(groups),
        f"twins ({len(twins)}): " + (", ".join(f"{a} = {b}" for a, b in twins) or "none"),
        f"detection: {goal}, horizon {target.horizon:g} s",
        *_vessel_lines(config),
        "isolability of single sensor faults:",
        *(f"  {line}" for line in isolability_lines(config)),
    ]


def _vessel_lines(config: PlantConfig) -> list[str]:
    """The ``[vessel]`` and ``[tracking]`` tables, when present."""
    lines = []
    if config.vessel is not None:
        names = config.vessel.thrusters
        lines.append(f"vessel: thrusters {', '.join(names)} (columns {names[0]}.<column> …)")
    tracking = config.tracking
    if tracking is not None:
        lines.append("on-line identification: " + (
            f"adapted over {tracking.adaptation_time:g} s, memory {tracking.memory:g} s, "
            f"process change at {tracking.false_alarm:g} held {tracking.persistence:g} s"
            if tracking.enabled else "off"))
    return lines


def isolability_lines(config: PlantConfig) -> list[str]:
    """One line per instrument: detectable / isolable, and why."""
    from dpfdi.rules.isolability import isolability

    names = [i.name for i in config.instruments]
    lines = []
    for entry in isolability(config.system(), names):
        verdict = ("isolable" if entry.isolable else "group only" if entry.group_isolable
                   else "detectable, not isolable" if entry.detectable else "not detectable")
        lines.append(f"{entry.sensor}: {verdict} — {entry.reason}")
    return lines
