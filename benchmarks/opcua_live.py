"""The live loop over OPC UA: latency and CPU.

Latency to the published validated value, and the loop's CPU.

``dpfdi sim-server`` serves the simulated vessel's four thrusters in real time (10 Hz);
``dpfdi run --source opcua:… --publish …`` supervises all four, both links over
Basic256Sha256 Sign & Encrypt with a user name, exactly as a vessel would run it. A client
subscribes to each thruster's validated shaft speed (publishing interval 20 ms) and
takes, for every value it receives, the time since the reading's SourceTimestamp —
which the published value carries — so the latency covers the source's subscription,
the alignment, the supervisor, the publisher and the client's own subscription. The
CPU is that of the ``dpfdi run`` process over the measured window (user + system, as a
share of one core), the simulator's apart.

Goal: 99th percentile of the latency at most 200 ms (FAIL and exit status 1 otherwise).
Run: ``.venv/bin/python benchmarks/opcua_live.py [--seconds 60]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

GOAL = 0.200  # seconds, 99th percentile
THRUSTERS = ("T1", "T2", "T3", "T4")


def cpu_seconds(pid: int) -> float:
    """User + system CPU of a process so far [s]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start(*args: str) -> tuple[subprocess.Popen[str], list[str]]:
    process = subprocess.Popen([sys.executable, "-m", "dpfdi", *args], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    lines: list[str] = []

    def read(stream: Any) -> None:
        for line in stream:
            lines.append(line)

    threading.Thread(target=read, args=(process.stdout,), daemon=True).start()
    threading.Thread(target=read, args=(process.stderr,), daemon=True).start()
    return process, lines


def wait_for(lines: list[str], pattern: str, process: subprocess.Popen[str]) -> str:
    deadline = time.monotonic() + 180.0
    while time.monotonic() < deadline:
        for line in lines:
            found = re.search(pattern, line)
            if found:
                return found.group(1)
        if process.poll() is not None:
            break
        time.sleep(0.2)
    raise SystemExit(f"FAIL: no line matching {pattern!r}: {''.join(lines)}")


async def measure(url: str, folder: Path, seconds: float, run_pid: int) -> dict[str, Any]:
    from asyncua import Client
    from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

    client = Client(url, timeout=30, watchdog_intervall=10.0)
    client.application_uri = "urn:dpfdi:benchmark"
    await client.set_security(SecurityPolicyBasic256Sha256, str(folder / "client.der"),
                              str(folder / "client.pem"))
    client.set_user("dpo")
    client.set_password("bridge-secret")
    await client.connect()
    latencies: list[float] = []
    qualities: list[bool] = []

    class Handler:
        recording = False

        def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
            received = time.time()
            datavalue = data.monitored_item.Value
            if self.recording and datavalue.SourceTimestamp is not None:
                latencies.append(received - datavalue.SourceTimestamp.timestamp())
                qualities.append(datavalue.StatusCode.is_good())

    handler = Handler()
    subscription = await client.create_subscription(20, handler)
    await subscription.subscribe_data_change(
        [client.get_node(f"ns=2;s={name}.shaft_speed") for name in THRUSTERS], queuesize=50)
    await asyncio.sleep(5.0)  # connections settled
    handler.recording = True
    cpu0, wall0 = cpu_seconds(run_pid), time.monotonic()
    await asyncio.sleep(seconds)
    cpu = (cpu_seconds(run_pid) - cpu0) / (time.monotonic() - wall0)
    handler.recording = False
    await client.disconnect()
    return {"latencies": latencies, "good": qualities, "cpu": cpu}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measured window [s]")
    options = parser.parse_args()
    from dpfdi.api import identify, simulate
    from dpfdi.hmi.users import add_user
    from dpfdi.opcua.security import make_certificate

    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        identify(simulate(duration=600.0, seed=1)).save(folder / "model.json")  # a step test
        for stem, uri in (("dpfdi", "urn:dpfdi:supervisor"), ("sim", "urn:dpfdi:simulated-vessel"),
                          ("client", "urn:dpfdi:benchmark")):
            make_certificate(folder / f"{stem}.der", folder / f"{stem}.pem", uri)
        add_user(folder / "sim-users.toml", "dpfdi", "operator", "plc-secret")
        add_user(folder / "bridge-users.toml", "dpo", "operator", "bridge-secret")
        (folder / "password.txt").write_text("plc-secret\n")
        config = folder / "vessel.toml"
        subprocess.run([sys.executable, "-m", "dpfdi", "config", "init", str(config)],
                       check=True, capture_output=True)
        table = {"node_template": "ns=2;s={thruster}.{instrument}",
                 "certificate": str(folder / "dpfdi.der"), "private_key": str(folder / "dpfdi.pem"),
                 "user": "dpfdi", "password_file": str(folder / "password.txt"),
                 "publish_users": str(folder / "bridge-users.toml")}
        config.write_text(config.read_text() + f"\n[vessel]\nthrusters = {json.dumps(THRUSTERS)}"
                          "\n\n[opcua]\n" + "\n".join(f"{k} = {json.dumps(v)}"
                                                      for k, v in table.items()) + "\n")
        sim, sim_lines = start(
            "sim-server", "--vessel", "--endpoint", "opc.tcp://127.0.0.1:0", "--speed", "1",
            "--duration", str(options.seconds + 600.0), "--certificate", str(folder / "sim.der"),
            "--private-key", str(folder / "sim.pem"), "--users", str(folder / "sim-users.toml"))
        run = None
        try:
            source = wait_for(sim_lines, r"on (opc\.tcp://\S+)", sim)
            run, run_lines = start(
                "run", "--source", f"opcua:{source}", "--config", str(config), "--model",
                str(folder / "model.json"), "--db", str(folder / "live.db"),
                "--publish", "opc.tcp://127.0.0.1:0")
            published = wait_for(run_lines, r"publishing on (opc\.tcp://\S+)", run)
            sim_cpu0, wall0 = cpu_seconds(sim.pid), time.monotonic()
            result = asyncio.run(measure(published, folder, options.seconds, run.pid))
            sim_cpu = (cpu_seconds(sim.pid) - sim_cpu0) / (time.monotonic() - wall0)
        finally:
            for process in (run, sim):
                if process is not None:
                    process.kill()
                    process.wait()
    latency = np.asarray(result["latencies"])
    if latency.size == 0:
        print("FAIL: no validated value received")
        return 1
    median, p99 = np.percentile(latency, [50, 99])
    print(f"live loop, 4 thrusters at 10 Hz, Basic256Sha256 Sign&Encrypt, {options.seconds:g} s: "
          f"{latency.size} validated values received ({np.mean(result['good']):.0%} Good)")
    print(f"latency SourceTimestamp -> published validated value: median {median * 1e3:.0f} ms, "
          f"p99 {p99 * 1e3:.0f} ms, max {latency.max() * 1e3:.0f} ms (goal p99 <= "
          f"{GOAL * 1e3:.0f} ms)")
    print(f"CPU of dpfdi run: {result['cpu']:.0%} of one core; simulator {sim_cpu:.0%}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if p99 > GOAL:
        print(f"FAIL: p99 latency {p99 * 1e3:.0f} ms > {GOAL * 1e3:.0f} ms")
        return 1
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
