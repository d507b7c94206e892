"""CPU per sample of on-line supervision and of diagnosis, against a bare numpy pass.

One 600 s, 10 Hz recording of the default thruster (the supervision profile, a bias
on ``ia_r`` at 300 s) is processed in this one process by:

- ``dpfdi run --no-tracking`` and ``dpfdi run --tracking`` (the typer command itself,
  through typer's ``CliRunner``: CSV source, scheduler, SQLite store, checkpoints; the
  command tree is built once, as a process builds it once, not at every invocation); with
  tracking the configuration adapts the model over 120 s, so that every test of the
  thruster runs over the remaining 480 s;
- ``dpfdi run --tracking --speed 1``: the same recording as a live feed, in real time —
  each sample stepped alone when the clock reaches its time, a commit every second, a
  checkpoint every minute (the command's cadence at a given speed). The clock is one
  that advances when the run sleeps, so real time costs no waiting: the CPU is that of a
  real-time run;
- :func:`dpfdi.diagnosis.diagnose` on the table in memory;
- a bare numpy pass: the four group functions (Gaussian smoothing and derivative by
  ``np.convolve``) and the six pair residuals, nothing else.

CPU time (``time.process_time``, the least of several rounds, each round measuring
every figure once after the other) per sample is printed for each, and its ratio to
the bare pass, measured side by side so that the machine's load cancels. Goals: on
line ≤ 150× the bare pass, batch ≤ 25×, and a live feed ≤ 100 µs of CPU a sample (so that
one core supervises a hundred thrusters at 10 Hz with room to spare); a goal missed
prints FAIL and the script exits with status 1.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from collections.abc import Callable
from itertools import combinations
from pathlib import Path

import numpy as np
import pandas as pd
import typer.testing
from typer.main import get_command
from typer.testing import CliRunner

import dpfdi.application.runner
from dpfdi.cli import app
from dpfdi.configuration import THRUSTER
from dpfdi.diagnosis import diagnose
from dpfdi.filters import GaussianSmoother
from dpfdi.identify import identify
from dpfdi.identify.model import IdentifiedModel
from dpfdi.plant import StepTest, simulate
from dpfdi.scenario import SUPERVISION_PROFILE
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources import write_recording

DURATION = 600.0
ONLINE_GOAL = 150.0
BATCH_GOAL = 25.0
#: CPU a sample of a live feed [µs].
LIVE_GOAL = 100.0
#: Adaptation of the tracked model before the tests start [s].
ADAPTATION = 120.0
#: Rounds of the measurements (the least CPU time counts: a busy machine only adds).
REPEATS = 5


def cpu_seconds(function: Callable[[], object], repeats: int) -> float:
    """Least CPU time of ``repeats`` calls."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        function()
        best = min(best, time.process_time() - start)
    return best


class DataClock:
    """A monotonic clock that advances when the run sleeps: a run in real time, with every
    wait already over."""

    def __init__(self) -> None:
        self.now = 0.0

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(seconds, 0.0)


def bare_pass(table: pd.DataFrame, model: IdentifiedModel) -> np.ndarray:
    """The four group functions and the six residuals, numpy alone."""
    smoother: GaussianSmoother = model.smoother
    g = smoother.smoothing_kernel[::-1]
    dg = smoother.derivative_kernel[::-1]
    margin = smoother.margin
    theta = model.theta

    def smooth(x: np.ndarray, kernel: np.ndarray = g) -> np.ndarray:
        return np.convolve(np.pad(x, margin, mode="edge"), kernel, mode="valid")

    outputs = []
    for current, voltage in (("ia", "va"), ("ia_r", "va_r")):
        i = table[current].to_numpy(float)
        v = table[voltage].to_numpy(float)
        outputs.append(smooth(v * i) - theta[0] * smooth(i * i))
    for speed in ("n", "n_r"):
        n = table[speed].to_numpy(float)
        square = n * n
        cubic = square * np.abs(n)
        outputs.append(theta[1] * smooth(square / 2.0, dg) + theta[2] * smooth(square)
                       + theta[3] * smooth(np.where(n >= 0, cubic, 0.0))
                       + theta[4] * smooth(np.where(n < 0, cubic, 0.0)))
    order = (0, 2, 1, 3)  # MVa, MVr, MVa', MVr'
    groups = [outputs[k] for k in order]
    return np.array([groups[a] - groups[b] for a, b in combinations(range(4), 2)])


def main() -> int:
    model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    fault = parse_fault("ia_r:bias=200@300")
    table = measure(simulate(SUPERVISION_PROFILE, DURATION), [fault], seed=2)
    samples = len(table)
    runner = CliRunner()
    command = get_command(app)  # what a process builds once from the annotations
    typer.testing._get_command = lambda _: command  # type: ignore[attr-defined]
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "recording.csv"
        write_recording(table, path)
        model_path = Path(folder) / "model.json"
        model.save(model_path)
        config = Path(folder) / "tracking.toml"
        result = runner.invoke(app, ["config", "init", str(config)])
        if result.exit_code != 0:
            raise SystemExit(result.output)
        text = config.read_text()
        config.write_text(text + f"\n[tracking]\nenabled = true\nadaptation_time = {ADAPTATION}\n")
        stores = iter(range(1000))

        def online(*extra: str) -> Callable[[], None]:
            def once() -> None:
                db = Path(folder) / f"store{next(stores)}.db"
                result = runner.invoke(app, ["run", "--source", f"csv:{path}", "--model",
                                             str(model_path), "--db", str(db), *extra])
                if result.exit_code != 0:
                    raise SystemExit(f"dpfdi run failed: {result.output}")
            return once

        def live() -> None:
            clock, dpfdi.application.runner.clock = dpfdi.application.runner.clock, DataClock()
            try:
                online("--config", str(config), "--tracking", "--speed", "1")()
            finally:
                dpfdi.application.runner.clock = clock

        measured: dict[str, tuple[Callable[[], object], int]] = {
            "bare numpy pass": (lambda: bare_pass(table, model), 40),
            "diagnose": (lambda: diagnose(table, model, THRUSTER), 2),
            "dpfdi run --no-tracking": (online("--no-tracking"), 1),
            "dpfdi run --tracking": (online("--config", str(config), "--tracking"), 1),
            "live, --speed 1": (live, 1),
        }
        for function, _ in measured.values():  # caches and imports warm
            function()
        # Round after round, each figure measured again beside the others: a machine
        # busy for a while slows them all, and each keeps its least CPU time.
        for _ in range(REPEATS):
            for name, (function, calls) in measured.items():
                figures[name] = min(figures.get(name, math.inf), cpu_seconds(function, calls))
    bare = figures["bare numpy pass"]
    goals = {"diagnose": BATCH_GOAL, "dpfdi run --no-tracking": ONLINE_GOAL,
             "dpfdi run --tracking": ONLINE_GOAL}
    print(f"{samples} samples ({DURATION:g} s at 10 Hz), CPU time, best of several runs")
    print(f"{'':<28}{'µs/sample':>12}{'× bare':>10}{'goal':>9}  verdict")
    failed = False
    for name, seconds in figures.items():
        ratio = seconds / bare
        micros = 1e6 * seconds / samples
        goal = goals.get(name)
        if name == "live, --speed 1":
            met, goal_text = micros <= LIVE_GOAL, f"{LIVE_GOAL:.0f} µs"
        else:
            met, goal_text = goal is None or ratio <= goal, "" if goal is None else f"{goal:.0f}×"
        verdict = "" if not goal_text else ("ok" if met else "FAIL")
        failed |= verdict == "FAIL"
        print(f"{name:<28}{micros:>12.2f}{ratio:>10.1f}{goal_text:>9}  {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
