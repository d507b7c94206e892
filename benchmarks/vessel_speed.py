"""Time one simulated hour of the four-thruster DP vessel against the single-thruster plant.

Prints, best of three runs each, the wall-clock seconds of
``simulate_vessel(3600.0, "moderate")`` (hull, weather, DP loop and four
thrusters, RK4 at 10 Hz vectorised over the thrusters) and of
``dpfdi.plant.simulate(StationKeeping(), 3600.0)`` (one thruster, five scalar
RK4 steps per 0.1 s sample), with the speed-up over real time of each.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from dpfdi.plant import StationKeeping, simulate
from dpfdi.plant.vessel import simulate_vessel

DURATION = 3600.0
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


if __name__ == "__main__":
    main()
