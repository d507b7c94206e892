"""Human-readable rendering of models and verdicts for the terminal (rich)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from rich.console import Console
from rich.table import Table

from dpfdi.diagnosis import Diagnosis
from dpfdi.identify.model import IdentifiedModel
from dpfdi.rules.isolability import SensorIsolability
from dpfdi.sensors.instruments import DEFAULT_INSTRUMENTS

if TYPE_CHECKING:  # the scenario imports the plant's simulation, which diagnose never needs
    from dpfdi.scenario import Scenario

__all__ = [
    "fault_line",
    "matrix_table",
    "print_demo",
    "print_diagnosis",
    "print_isolability",
    "print_model",
    "unit_of",
]

_UNITS = {
    "active.armature_resistance": "ohm",
    "reactive.inertia_term": "W·s²",
    "reactive.friction_term": "W·s²",
    "reactive.load_ahead": "W·s³",
    "reactive.load_astern": "W·s³",
}


def print_model(console: Console, model: IdentifiedModel) -> None:
    """Identified parameters with standard errors and 95 % intervals."""
    from dpfdi.tables import print_rows

    low, high = model.interval(0.95)
    errors = np.sqrt(np.diag(model.covariance))
    rows = [[name, f"{model.theta[k]:.5g}", f"{errors[k]:.2g}",
             f"{low[k]:.4g} … {high[k]:.4g}", _UNITS.get(name, "")]
            for k, name in enumerate(model.parameter_names)]
    # Plain columns: no name or interval is cut or wrapped at 80 columns.
    print_rows(console, "Identified model (least squares, eqs. 8–10)",
               ["parameter", "estimate", "std. error", "95 % interval", "unit"], rows)
    console.print(
        f"s² = {model.residual_variance:.4g} W², {model.samples} equations at "
        f"{model.sample_rate:g} Hz; instrument noise σ: "
        + ", ".join(noise_text(model, k) for k in model.noise), soft_wrap=True,
    )


def noise_text(model: IdentifiedModel, instrument: str) -> str:
    """An instrument's noise, with its twin estimate beside it where it was declared.

    A declared value the estimate misses by more than 20 % is marked: the twin tests
    use the declared one.
    """
    used = model.noise[instrument]
    estimate = model.twin_noise.get(instrument)
    if estimate is None or estimate == used:
        return f"{instrument} {used:.3g}"
    far = not (0.8 * used <= estimate <= 1.25 * used)
    return (f"{instrument} {used:.3g} (declared; twin estimate {estimate:.3g}"
            + (", check the declared value)" if far else ")"))


def matrix_table(diagnosis: Diagnosis, title: str = "Rule-base matrix") -> Table:
    """The matrix as a table with the groups as row and column headers."""
    table = Table(title=title, show_lines=False)
    table.add_column("")
    for name in diagnosis.groups:
        table.add_column(name, justify="center")
    for name, row in zip(diagnosis.groups, diagnosis.matrix, strict=True):
        faulty = name == diagnosis.faulty_group
        cells = [f"[bold red]{v}[/]" if v == 0 else str(v) for v in row]
        table.add_row(f"[bold red]{name}[/]" if faulty else name, *cells)
    return table


def unit_of(sensor: str) -> str:
    """Unit of a default thruster instrument (empty when unknown)."""
    return next((i.unit for i in DEFAULT_INSTRUMENTS if i.name == sensor), "")


def fault_line(diagnosis: Diagnosis) -> str | None:
    """``ia_r: bias +200 A (±0.6 A), since t = 120.0 s`` for an isolated fault."""
    if diagnosis.fault is None or diagnosis.faulty_device is None:
        return None
    return diagnosis.fault.describe(diagnosis.faulty_device, unit_of(diagnosis.faulty_device))


def print_isolability(console: Console, report: Sequence[SensorIsolability]) -> None:
    """Which single sensor faults are detectable and isolable, and why (its own line)."""
    from dpfdi.tables import print_rows

    rows = [[entry.sensor, ", ".join(entry.groups) or "—",
             "yes" if entry.detectable else "no",
             "yes" if entry.isolable else ("group only" if entry.group_isolable else "no"),
             entry.reason] for entry in report]
    print_rows(console, "Isolability of single sensor faults",
               ["sensor", "groups", "detectable", "isolable", "why"], rows, below=True)


def print_diagnosis(console: Console, diagnosis: Diagnosis) -> None:
    """The verdict: matrix, faulty group and device, detection time, fault type and size."""
    console.print(matrix_table(diagnosis))
    if diagnosis.status == "healthy":
        console.print("[green]status: healthy[/] — " + diagnosis.explanation)
        return
    isolated = "" if diagnosis.isolated_at is None else (
        f", isolated at t = {diagnosis.isolated_at:.1f} s")
    console.print(f"detected at t = {diagnosis.detected_at:.1f} s{isolated}")
    if diagnosis.status == "isolated":
        console.print(
            f"[bold red]status: isolated[/] — faulty group {diagnosis.faulty_group}, "
            f"faulty device [bold]{diagnosis.faulty_device}[/]"
        )
        line = fault_line(diagnosis)
        if line:
            console.print(f"[bold]{line}[/]")
    else:
        candidates = ", ".join(diagnosis.candidates) or "none"
        console.print(
            f"[bold yellow]status: ambiguous[/] — candidates: {candidates}"
        )
    console.print(diagnosis.explanation)


def print_demo(console: Console, scenario: Scenario) -> None:
    """The paper's scenario, explained for a DP engineer."""
    fault = scenario.faults[0] if scenario.faults else None
    console.rule("dpfdi demo — sensor FDI by functional and physical redundancy")
    console.print(
        "1. Step test: the thruster follows 14 torque set-point steps ahead and astern "
        f"({len(scenario.identification_data) / scenario.model.sample_rate:.0f} s, "
        f"{scenario.model.sample_rate:g} Hz), instruments I_a, I'_a, V_a, V'_a, n, n'."
    )
    console.print(
        "2. Identification: the active function MVa (power from the drive's electrical "
        "side, I_a·V_a − R_a·I_a²) and the reactive function MVr (power absorbed by shaft "
        "and propeller at speed n) are fitted at once by least squares:"
    )
    print_model(console, scenario.model)
    if fault is not None:
        console.print(
            f"3. Supervision: at t = {fault.start:g} s the redundant current sensor "
            f"{fault.sensor} develops a {fault.kind} fault ({_fault_size(fault)})."
        )
    diagnosis = scenario.diagnosis
    console.print(matrix_table(diagnosis, title="Rule-base matrix at isolation (Table II)"))
    console.print(
        "Entry (i, j) is 1 while the sequential tests (CUSUM for a shift, variance CUSUM, "
        "drift GLR) accept that groups i and j agree: their residual is normalised by the "
        "spread the identification predicts and whitened, and the thresholds give one false "
        "alarm per 90 days of the thruster."
    )
    if diagnosis.status == "isolated":
        console.print(
            f"[bold red]Faulty group: {diagnosis.faulty_group}[/] — its row and column are 0: it "
            "disagrees with every other group, which all agree with each other."
        )
        console.print(
            f"[bold red]Faulty device: {diagnosis.faulty_device}[/] — of the group's devices only "
            f"it disagrees with its twin. Detected at t = {diagnosis.detected_at:.1f} s, "
            f"isolated at t = {diagnosis.isolated_at:.1f} s."
        )
        line = fault_line(diagnosis)
        if line:
            console.print(f"[bold]Fault identified: {line}[/] (95 % interval)")
    else:
        print_diagnosis(console, diagnosis)


def _fault_size(fault: object) -> str:
    for attribute, unit in (("size", "A"), ("rate", "A/s"), ("sigma", "A"), ("factor", "×")):
        if hasattr(fault, attribute):
            return f"{attribute} {getattr(fault, attribute):g} {unit}"
    return "stuck"
