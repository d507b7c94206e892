"""The single thruster at sea: the acceptance figures of the unmeasured-inflow design.

Station keeping with the inflow at its largest setting (current 0.5 m/s, variation peak
0.3 m/s), the models from one step test at the quay, everything through the shipped
configuration and the same code as `dpfdi run` / `dpfdi diagnose`:

1. fault-free hours (several seeds): sensor alarms of `run` with and without tracking,
   and the verdicts of `diagnose` on every ten-minute segment;
2. each fault type on each sensor (30 cases: 6 % of the reading for bias and gain, 6 %
   per minute for drift, 12 noise standard deviations for precision, stuck), at 300 s of
   a 600 s recording for `diagnose`, and at 1500 s of a 40-minute recording for `run`
   with tracking: the device and the type;
3. the time `run` spends without its twin tests after the first adaptation, and the
   re-adaptations.

Goals (FAIL and a non-zero exit otherwise): no alarm (sensor or process change) and
>= 99 % healthy segments without fault, none isolated; diagnose >= 29 of 30 right,
0 wrong; run with tracking 30 of 30 right with the right type, 0 wrong; < 5 % of the
time without twin tests after the first adaptation.

    python benchmarks/sea_acceptance.py [--hours 10] [--cases 30]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import pandas as pd

import dpfdi
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response, StationKeeping, StepTest, simulate
from dpfdi.plant.inflow import Inflow
from dpfdi.sensors import measure, parse_fault

SENSORS = ("ia", "ia_r", "va", "va_r", "n", "n_r")
TYPES = ("bias", "drift", "precision", "gain", "stuck")
SENSOR_ALARMS = ("sensor-fault", "range", "reconfigured")


def fault_spec(clean: pd.DataFrame, model: IdentifiedModel, sensor: str, kind: str,
               start: float) -> str:
    reading = float(np.mean(np.abs(clean[sensor])))
    size = {"bias": 0.06 * reading, "drift": 0.06 * reading / 60.0,
            "precision": 12.0 * model.noise[sensor], "gain": 1.06}
    value = "" if kind == "stuck" else f"={size[kind]:.6g}"
    return f"{sensor}:{kind}{value}@{start:g}"


def at_sea(duration: float, seed: int) -> Response:
    return simulate(StationKeeping(seed=seed), duration, inflow=Inflow.level("rough", seed=seed))


def run(config: dpfdi.PlantConfig, model: IdentifiedModel, table: pd.DataFrame,
        tracking: bool) -> tuple[dpfdi.Supervisor, list[dpfdi.Event], float]:
    """Feed the recording; the events and the share of the time without twin tests after
    the first adaptation."""
    supervisor = dpfdi.Supervisor.from_config(config, model, tracking=tracking)
    columns = [c for c in table.columns if c != "time"]
    values, times = table[columns].to_numpy(), table["time"].to_numpy()
    events: list[dpfdi.Event] = []
    adapted, blind, after = False, 0, 0
    for k in range(len(times)):
        events += supervisor.update(float(times[k]), dict(zip(columns, values[k], strict=True)))
        adapted = adapted or any(e.kind == "identification" for e in events[-3:])
        if adapted or not tracking:
            after += 1
            blind += supervisor.monitor is None
    return supervisor, events, blind / max(after, 1)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--hours", type=int, default=10, help="fault-free hours (0: none)")
    parser.add_argument("--cases", type=int, default=30)
    arguments = parser.parse_args()
    started = time.perf_counter()
    config = dpfdi.load_config()
    model = dpfdi.identify(measure(simulate(StepTest(), 600.0), seed=11), config)
    failures: list[str] = []

    print(f"1. fault-free, {arguments.hours} h at sea (one hour per seed)")
    alarms = {True: 0, False: 0}
    process_changes = 0
    segments, healthy, isolated_clean, blind_share = 0, 0, 0, []
    readaptations = 0
    for seed in range(1, arguments.hours + 1):
        table = measure(at_sea(3600.0, seed), seed=seed)
        for start in range(0, 3600, 600):
            part = table.iloc[start * 10:(start + 600) * 10].reset_index(drop=True)
            verdict = dpfdi.diagnose(part, model, config)
            segments += 1
            healthy += verdict.status == "healthy"
            isolated_clean += verdict.status == "isolated"
        for tracking in (False, True):
            supervisor, events, blind = run(config, model, table, tracking)
            sensor = [a for a in supervisor.alarms.alarms() if a.kind in SENSOR_ALARMS]
            alarms[tracking] += len(sensor)
            process_changes += sum(a.kind == "process-change" for a in supervisor.alarms.alarms())
            if tracking:
                blind_share.append(blind)
                readaptations += sum(e.data.get("reason") == "model mismatch" for e in events)
        print(f"   seed {seed}: done ({time.perf_counter() - started:.0f} s)", flush=True)
    share = 100.0 * healthy / max(segments, 1)
    blind_share = blind_share or [0.0]
    print(f"   run without tracking: {alarms[False]} sensor alarms; with tracking: "
          f"{alarms[True]}, and {process_changes} process-change alarms")
    print(f"   diagnose: {healthy}/{segments} ten-minute segments healthy ({share:.1f} %), "
          f"{isolated_clean} isolated")
    print(f"   time without twin tests after the first adaptation: "
          f"{100 * max(blind_share):.2f} % at most; re-adaptations: {readaptations}")
    if alarms[False] or alarms[True]:
        failures.append(f"fault-free sensor alarms: {alarms[False]} / {alarms[True]}")
    if process_changes:
        failures.append(f"fault-free process-change alarms: {process_changes}")
    if segments and (share < 99.0 or isolated_clean):
        failures.append(f"fault-free segments: {share:.1f} % healthy, {isolated_clean} isolated")
    if max(blind_share) >= 0.05:
        failures.append(f"{100 * max(blind_share):.1f} % of the time without twin tests")

    cases = [(s, k) for k in TYPES for s in SENSORS][: arguments.cases]
    print(f"\n2. {len(cases)} faults at sea")
    short = at_sea(600.0, 21)
    long = at_sea(2400.0, 22)
    clean_short, clean_long = measure(short, seed=21), measure(long, seed=22)
    right = {"diagnose": 0, "run": 0}
    wrong = {"diagnose": 0, "run": 0}
    rows = []
    for sensor, kind in cases:
        table = measure(short, [parse_fault(fault_spec(clean_short, model, sensor, kind, 300.0))],
                        seed=21)
        verdict = dpfdi.diagnose(table, model, config)
        batch = (verdict.faulty_device, verdict.fault.kind if verdict.fault else None)
        if verdict.status == "isolated":
            right["diagnose"] += batch == (sensor, kind) or verdict.faulty_device == sensor
            wrong["diagnose"] += verdict.faulty_device != sensor
        table = measure(long, [parse_fault(fault_spec(clean_long, model, sensor, kind, 1500.0))],
                        seed=22)
        _, events, _ = run(config, model, table, tracking=True)
        found = next((e for e in events if e.kind == "verdict"), None)
        online = (found.data.get("faulty_device"), found.data.get("fault_type")) if found else (
            None, None)
        # The alarm carries the best estimate: the refinement on a minute more of data.
        refined = [e for e in events if e.kind == "fault-estimate" and e.sensor == online[0]]
        if refined:
            online = (online[0], refined[-1].data.get("fault_type"))
        right["run"] += online == (sensor, kind)
        wrong["run"] += found is not None and online[0] not in (None, sensor)
        delay = f"{found.time - 1500.0:6.1f} s" if found else "   -"
        rows.append(f"   {sensor:<5} {kind:<9} diagnose {str(batch[0]):<5} {str(batch[1]):<9}"
                    f"  run {str(online[0]):<5} {str(online[1]):<9} after {delay}")
        print(rows[-1], flush=True)
    print(f"   diagnose: {right['diagnose']}/{len(cases)} right, {wrong['diagnose']} wrong; "
          f"run with tracking: {right['run']}/{len(cases)} right with the type, "
          f"{wrong['run']} wrong ({time.perf_counter() - started:.0f} s)")
    need = len(cases) - (1 if len(cases) >= 30 else 0)
    if right["diagnose"] < need or wrong["diagnose"]:
        failures.append(f"diagnose {right['diagnose']}/{len(cases)}, {wrong['diagnose']} wrong")
    if right["run"] < len(cases) or wrong["run"]:
        failures.append(f"run {right['run']}/{len(cases)}, {wrong['run']} wrong")
    for failure in failures:
        print(f"FAIL: {failure}")
    if not failures:
        print("OK: every goal met")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
