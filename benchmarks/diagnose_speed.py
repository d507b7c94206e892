"""Time `dpfdi diagnose` on a 10-minute, 10 Hz recording (6000 samples).

Prints the reading of the CSV, the diagnosis itself, both together, and the whole
command in a new process (interpreter start and imports included), best of several
runs of each (CPU time in process; the command's wall clock and CPU time), next to
the goals: the diagnosis 0.2 s in process, the command 1 s of CPU (its wall clock is
printed too, but on a shared machine it measures the others' load). A goal missed
prints FAIL and the script exits with status 1.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dpfdi.configuration import THRUSTER
from dpfdi.diagnosis import check_sampling, diagnose
from dpfdi.identify import identify
from dpfdi.plant import StepTest, simulate
from dpfdi.scenario import SUPERVISION_PROFILE
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources import read_recording, write_recording

#: Goals [s]: the diagnosis in process, the whole command in a new process.
DIAGNOSIS_GOAL = 0.2
COMMAND_GOAL = 1.0
REPEATS = 5


def best_of(function: object, repeats: int = REPEATS) -> float:
    """Least CPU seconds of ``repeats`` calls (the machine may be busy)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        function()  # type: ignore[operator]
        best = min(best, time.process_time() - start)
    return best


def command_seconds(command: list[str], repeats: int) -> tuple[float, float]:
    """Least wall-clock and CPU seconds (user + system) of the command in a new process."""
    wall, cpu = float("inf"), float("inf")
    for _ in range(repeats):
        before = os.times()
        start = time.perf_counter()
        subprocess.run(command, capture_output=True, check=True)
        wall = min(wall, time.perf_counter() - start)
        after = os.times()
        cpu = min(cpu, after.children_user + after.children_system
                  - before.children_user - before.children_system)
    return wall, cpu


def main() -> int:
    model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    fault = parse_fault("ia_r:bias=200@300")
    table = measure(simulate(SUPERVISION_PROFILE, 600.0), [fault], seed=2)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "ten_minutes.csv"
        write_recording(table, path)
        read = best_of(lambda: read_recording(path))
        work = best_of(lambda: diagnose(table, model, THRUSTER))

        def whole() -> None:
            recording = read_recording(path)
            check_sampling(recording, model, str(path))
            diagnose(recording, model, THRUSTER)

        total = best_of(whole)
        model_path = Path(folder) / "model.json"
        model.save(model_path)
        command = [sys.executable, "-m", "dpfdi", "diagnose", str(path), "--model", str(model_path)]
        process, process_cpu = command_seconds(command, 3)
    rows = (("read + validate CSV", read, None), ("diagnose", work, DIAGNOSIS_GOAL),
            ("both", total, None), ("dpfdi diagnose (process), wall", process, None),
            ("  its CPU time", process_cpu, COMMAND_GOAL))
    print(f"{'step':<28}{'seconds':>10}{'goal':>8}  verdict")
    failed = False
    for name, seconds, goal in rows:
        verdict = "" if goal is None else ("ok" if seconds <= goal else "FAIL")
        failed |= verdict == "FAIL"
        goal_text = "" if goal is None else f"{goal:g} s"
        print(f"{name:<28}{seconds:>10.3f}{goal_text:>8}  {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
