"""Detection and isolation against fault size, with and without an unmeasured inflow.

For each sensor and each inflow level (peak of its variation 0, 0.15 and 0.3 m/s; the
current 0, 0.25 and 0.5 m/s), ten-minute station-keeping recordings (several seeds)
get a bias of a range of sizes (per cent of the sensor's mean reading) at 300 s, and
`diagnose` with the quay's step-test model says what it finds. Printed: the rate of
detection and of isolation to the right sensor per size, the wrong isolations, the
fault-free verdicts, and the smallest bias isolated with 95 % probability per sensor at
each level next to the no-inflow figure (the price of robustness); drawn as a PNG.

Goals (FAIL and a non-zero exit otherwise): no healthy sensor blamed, no fault-free
recording with a verdict, and a 6 % bias isolated in at least 95 % of the recordings of
every sensor at every level.

    python benchmarks/robustness.py [--seeds N] [--png robustness.png]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from dpfdi.configuration import THRUSTER
from dpfdi.diagnosis import diagnose
from dpfdi.identify import identify
from dpfdi.plant import StationKeeping, StepTest, simulate
from dpfdi.plant.inflow import Inflow
from dpfdi.sensors import measure, parse_fault

SENSORS = ("ia", "ia_r", "va", "va_r", "n", "n_r")
#: Inflow levels: (label, current [m/s], peak of the variation [m/s]).
LEVELS = (("0 m/s", 0.0, 0.0), ("0.15 m/s", 0.25, 0.15), ("0.3 m/s", 0.5, 0.3))
#: Bias sizes, per cent of the sensor's mean reading.
SIZES = (0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0)
ONSET = 300.0
GOAL_SIZE = 6.0
GOAL_RATE = 0.95


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--png", type=Path, default=Path("robustness.png"))
    arguments = parser.parse_args()
    seeds = range(1, arguments.seeds + 1)
    started = time.perf_counter()
    model = identify(measure(simulate(StepTest(), 600.0), seed=11), THRUSTER)
    # isolated[level][sensor][size] = list of outcomes: "right", "wrong", "ambiguous", "none"
    outcomes: dict[str, dict[str, dict[float, list[str]]]] = {}
    fault_free: dict[str, list[str]] = {}
    blamed: list[str] = []
    for label, current, peak in LEVELS:
        outcomes[label] = {s: {size: [] for size in SIZES} for s in SENSORS}
        fault_free[label] = []
        for seed in seeds:
            inflow = Inflow(current=current, peak=peak, seed=seed)
            run = simulate(StationKeeping(seed=seed), 600.0, inflow=inflow)
            clean = measure(run, seed=seed)
            fault_free[label].append(diagnose(clean, model, THRUSTER).status)
            for sensor in SENSORS:
                reading = float(np.mean(np.abs(clean[sensor])))
                for size in SIZES:
                    spec = f"{sensor}:bias={size / 100 * reading:.6g}@{ONSET:g}"
                    table = measure(run, [parse_fault(spec)], seed=seed)
                    verdict = diagnose(table, model, THRUSTER)
                    if verdict.status == "isolated":
                        result = "right" if verdict.faulty_device == sensor else "wrong"
                        if result == "wrong":
                            blamed.append(f"{sensor} bias {size:g} % at {label}, seed {seed}: "
                                          f"{verdict.faulty_device} blamed")
                    elif verdict.status == "ambiguous":
                        result = "ambiguous"
                    else:
                        result = "none"
                    outcomes[label][sensor][size].append(result)
        print(f"  {label}: {len(seeds)} seeds done ({time.perf_counter() - started:.0f} s)",
              flush=True)
    failures = report(outcomes, fault_free, len(seeds))
    for line in blamed:
        print(f"  wrong: {line}")
    draw(outcomes, arguments.png)
    print(f"figure: {arguments.png}")
    for failure in failures:
        print(f"FAIL: {failure}")
    if not failures:
        print("OK: every goal met")
    return 1 if failures else 0


def rate(results: list[str], *accepted: str) -> float:
    return sum(r in accepted for r in results) / max(len(results), 1)


def smallest_isolated(by_size: dict[float, list[str]]) -> float | None:
    """The smallest size from which every larger one is isolated at GOAL_RATE."""
    found = None
    for size in sorted(by_size, reverse=True):
        if rate(by_size[size], "right") < GOAL_RATE:
            break
        found = size
    return found


def report(
    outcomes: dict[str, dict[str, dict[float, list[str]]]], fault_free: dict[str, list[str]],
    seeds: int,
) -> list[str]:
    failures = []
    print(f"\nbias at {ONSET:g} s of 600 s, {seeds} recordings per cell; "
          "detected % / isolated to the right sensor %")
    header = "sensor  inflow    " + "".join(f"{s:>10g}%" for s in SIZES)
    print(header)
    for sensor in SENSORS:
        for label, *_ in LEVELS:
            cells = outcomes[label][sensor]
            row = "".join(
                f"{100 * rate(cells[s], 'right', 'wrong', 'ambiguous'):>5.0f}/"
                f"{100 * rate(cells[s], 'right'):<5.0f}" for s in SIZES)
            print(f"{sensor:<7} {label:<9} {row}")
    wrong = sum(r == "wrong" for level in outcomes.values() for cells in level.values()
                for results in cells.values() for r in results)
    print(f"\nwrong isolations (a healthy sensor blamed): {wrong}")
    if wrong:
        failures.append(f"{wrong} isolations blamed a healthy sensor")
    for label, statuses in fault_free.items():
        verdicts = [s for s in statuses if s != "healthy"]
        print(f"fault-free at {label}: {len(statuses) - len(verdicts)}/{len(statuses)} healthy")
        if verdicts:
            failures.append(f"fault-free recordings at {label}: {', '.join(verdicts)}")
    print("\nsmallest bias isolated in >= 95 % of the recordings [% of the reading]")
    print("sensor  " + "".join(f"{label:>12}" for label, *_ in LEVELS) + "   price at 0.3 m/s")
    for sensor in SENSORS:
        sizes = [smallest_isolated(outcomes[label][sensor]) for label, *_ in LEVELS]
        text = "".join(f"{'-' if s is None else f'{s:g}':>12}" for s in sizes)
        price = (f"{sizes[-1] / sizes[0]:.1f}x" if sizes[0] and sizes[-1] else "-")
        print(f"{sensor:<7} {text}   {price:>8}")
        for (label, *_), size in zip(LEVELS, sizes, strict=True):
            if size is None or size > GOAL_SIZE:
                failures.append(f"{sensor} at {label}: a {GOAL_SIZE:g} % bias is not isolated "
                                f"in {100 * GOAL_RATE:g} % of the recordings")
    return failures


def draw(outcomes: dict[str, dict[str, dict[float, list[str]]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True, sharey=True)
    for axis, sensor in zip(axes.flat, SENSORS, strict=True):
        for (label, *_), colour in zip(LEVELS, ("0.2", "tab:blue", "tab:red"), strict=True):
            cells = outcomes[label][sensor]
            axis.plot(SIZES, [100 * rate(cells[s], "right") for s in SIZES], "o-",
                      color=colour, label=f"isolated, inflow {label}")
            axis.plot(SIZES, [100 * rate(cells[s], "right", "wrong", "ambiguous")
                              for s in SIZES], ":", color=colour)
        axis.set_xscale("log")
        axis.minorticks_off()
        axis.set_xticks(SIZES, [f"{s:g}" for s in SIZES])
        axis.axhline(100 * GOAL_RATE, color="0.7", lw=0.8)
        axis.set_title(sensor)
        axis.grid(alpha=0.3)
    for axis in axes[1]:
        axis.set_xlabel("bias [% of the reading]")
    for axis in axes[:, 0]:
        axis.set_ylabel("rate [%] (dotted: detected)")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    figure.suptitle("Bias isolated to the right sensor against its size, by unmeasured inflow")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
