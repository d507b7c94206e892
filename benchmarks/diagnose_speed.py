"""Time `dpfdi diagnose` on a 10-minute, 10 Hz recording (6000 samples).

Prints the reading of the CSV, the diagnosis itself, both together, and the whole
command in a new process (interpreter start and imports included), best of
several runs, next to the 2 s target.
"""

from __future__ import annotations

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

TARGET = 2.0
REPEATS = 5


def best_of(function: object, repeats: int = REPEATS) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()  # type: ignore[operator]
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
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
        process = best_of(lambda: subprocess.run(command, capture_output=True, check=True), 3)
    print(f"{'step':<28}{'seconds':>10}{'share of 2 s target':>22}")
    for name, seconds in (("read + validate CSV", read), ("diagnose", work), ("both", total),
                          ("dpfdi diagnose (process)", process)):
        print(f"{name:<28}{seconds:>10.3f}{seconds / TARGET:>21.1%}")


if __name__ == "__main__":
    main()
