"""How long an operator's action takes to reach a second browser of the operator station.

A store with one standing alarm (the paper's ia_r bias) is served on 127.0.0.1, first by
``dpfdi hmi`` beside the finished run, then by ``dpfdi run --hmi`` from the process that
supervises the thruster (at 6x real time, committing twice a second); an engineer shelves
and unshelves the alarm through the station's API, ``CYCLES`` times each, while a second
browser (Debian's chromium, Playwright) keeps the alarm list open. For every action the
time from the request to the second page showing the new state is measured. Goal: every
one within ``GOAL`` seconds (the page is pushed a change by server-sent events within a
quarter second and fetches its new part).
"""

from __future__ import annotations

import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from dpfdi.configuration import THRUSTER
from dpfdi.hmi import add_user
from dpfdi.identify import identify
from dpfdi.plant import StepTest, simulate
from dpfdi.sensors import measure

CYCLES = 10
GOAL = 1.0
CHROMIUM = "/usr/bin/chromium"
ARGUMENTS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run"]


def main() -> int:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER).save(folder / "m.json")
        add_user(folder / "users.toml", "chief", "engineer", "engineer-pass")
        run = ["run", "--source", "sim:step", "--fault", "ia_r:bias=400@90", "--model",
               str(folder / "m.json"), "--confirmation", "10"]
        users = ["--users", str(folder / "users.toml")]
        subprocess.run([sys.executable, "-m", "dpfdi", *run, "--duration", "150", "--db",
                        str(folder / "done.db")], check=True, stdout=subprocess.DEVNULL)
        failed = 0
        for label, command, stream in (
            ("dpfdi hmi beside a finished run",
             ["hmi", "--db", str(folder / "done.db"), *users, "--bind", "127.0.0.1:0"],
             "stdout"),
            ("dpfdi run --hmi, supervising at 6x real time",
             [*run, "--duration", "900", "--speed", "6", "--db", str(folder / "live.db"),
              *users, "--hmi", "127.0.0.1:0"], "stderr"),
        ):
            failed += serve_and_measure(label, command, stream)
        return 1 if failed else 0


def serve_and_measure(label: str, command: list[str], stream: str) -> int:
    """Start a station with ``command``, measure it, stop it; 1 if the goal was missed."""
    server = subprocess.Popen(
        [sys.executable, "-m", "dpfdi", *command], text=True,
        stdout=subprocess.PIPE if stream == "stdout" else subprocess.DEVNULL,
        stderr=subprocess.PIPE if stream == "stderr" else None)
    try:
        pipe = server.stdout if stream == "stdout" else server.stderr
        assert pipe is not None
        found = re.search(r"http://127\.0\.0\.1:\d+", pipe.readline())
        assert found, "the station did not start"
        return measure_latency(label, found.group(0))
    finally:
        server.terminate()
        server.wait(timeout=20)


def measure_latency(label: str, url: str) -> int:
    delays = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGUMENTS)
        watcher = browser.new_context().new_page()
        watcher.goto(f"{url}/alarms")
        watcher.wait_for_selector("#alarm-1", timeout=300_000)
        engineer = browser.new_context().new_page()
        engineer.goto(f"{url}/login")
        engineer.fill("#username", "chief")
        engineer.fill("#password", "engineer-pass")
        engineer.click("#login-submit")
        engineer.goto(f"{url}/alarms")
        token = engineer.locator("#alarm-actions input[name=csrf_token]").get_attribute("value")
        for _ in range(CYCLES):
            for action, state in (("shelve", "shelved"), ("unshelve", "active-unacknowledged")):
                started = time.perf_counter()
                answer = engineer.request.post(
                    f"{url}/api/alarms/1/{action}", headers={"X-CSRF-Token": token or ""},
                    data={"duration": 600, "comment": "latency measurement"})
                assert answer.ok, answer.text()
                watcher.wait_for_function(
                    "state => document.querySelector('#alarm-1 .state')?.textContent === state",
                    arg=state, timeout=30_000, polling=10)
                delays.append(time.perf_counter() - started)
        browser.close()
    worst = max(delays)
    print(f"{label}: action to second browser: median {statistics.median(delays):.3f} s, "
          f"worst {worst:.3f} s over {len(delays)} actions (goal {GOAL:g} s)")
    if worst > GOAL:
        print(f"FAIL: {label}: worst {worst:.3f} s > {GOAL:g} s")
        return 1
    print(f"ok: worst/goal = {worst / GOAL:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
