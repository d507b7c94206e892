"""Time one simulated hour of the four-thruster DP vessel against the single-thruster plant.

Prints, best of three runs each, the wall-clock seconds of
``simulate_vessel(3600.0, "moderate")`` (hull, weather, DP loop and four
thrusters, RK4 at 10 Hz vectorised over the thrusters) and of
``dpfdi.plant.simulate(StationKeeping(), 3600.0)`` (one thruster, five scalar
RK4 steps per 0.1 s sample), with the speed-up over real time of each; then
the CPU seconds one supervisor process takes to watch the four thrusters over
``SUPERVISED`` seconds of that hour, with on-line identification (adapting,
tracking, the tests of every pair and twin), sample by sample as live data
arrive; the same replayed from a recording read ahead (as ``dpfdi run`` replays
it, through :meth:`Fleet.expect`); and the same with the model kept as identified
(which does not describe station keeping: its tests alarm at once and the
isolation logic runs on every sample).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from dpfdi.application.runner import READ_AHEAD
from dpfdi.configuration import THRUSTER
from dpfdi.identify import identify
from dpfdi.plant import StationKeeping, StepTest, simulate
from dpfdi.plant.vessel import simulate_vessel
from dpfdi.sensors import measure, measure_vessel
from dpfdi.supervisor.fleet import Fleet
from dpfdi.supervisor.options import TrackingOptions
from dpfdi.supervisor.scheduler import Supervisor, SupervisorOptions

DURATION = 3600.0
SUPERVISED = 900.0
REPEATS = 3


def best_of(function: Callable[[], object], repeats: int = REPEATS) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    vessel = best_of(lambda: simulate_vessel(DURATION, "moderate", seed=1))
    single = best_of(lambda: simulate(StationKeeping(seed=1), DURATION))
    print(f"one simulated hour at 10 Hz, best of {REPEATS}")
    print(f"{'simulation':<44}{'seconds':>10}{'× real time':>14}")
    for name, seconds in (
        ("simulate_vessel: 4 thrusters, hull, DP loop", vessel),
        ("simulate: 1 thruster (dpfdi.plant)", single),
    ):
        print(f"{name:<44}{seconds:>10.2f}{DURATION / seconds:>14.0f}")
    print(f"vessel / single thruster: {vessel / single:.2f}")
    supervise()


def supervise() -> None:
    model = identify(measure(simulate(StepTest(), 600.0), seed=11), THRUSTER)
    table = measure_vessel(simulate_vessel(SUPERVISED, "moderate", seed=1), seed=5)
    columns = list(table.columns[1:])
    values = table[columns].to_numpy().tolist()
    rows = [dict(zip(columns, row, strict=True)) for row in values]
    times = table["time"].to_list()
    results = {}
    for name, tracking, ahead in (
        ("with on-line identification", TrackingOptions(), None),
        ("the same replayed, read ahead", TrackingOptions(), READ_AHEAD),
        ("model as identified (alarms: isolation runs)", None, None),
    ):
        fleet = Fleet({
            n: Supervisor(THRUSTER, model, options=SupervisorOptions(source=n, tracking=tracking))
            for n in ("T1", "T2", "T3", "T4")
        })
        start = time.process_time()
        for k, (t, reading) in enumerate(zip(times, rows, strict=True)):
            if ahead is not None and k % ahead == 0:
                fleet.expect(times[k : k + ahead], rows[k : k + ahead])
            fleet.step(t, reading)
            fleet.drain()
        results[name] = time.process_time() - start
    print(f"\nsupervising the 4 thrusters over {SUPERVISED:g} s of station keeping (one pass, "
          "CPU time)")
    print(f"{'supervisor':<44}{'seconds':>10}{'× real time':>14}")
    for name, seconds in results.items():
        print(f"{name:<44}{seconds:>10.2f}{SUPERVISED / seconds:>14.0f}")


if __name__ == "__main__":
    main()
