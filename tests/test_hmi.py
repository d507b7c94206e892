"""The operator station in a real browser (Debian's chromium driven by Playwright).

Every server is a real ``dpfdi`` process on 127.0.0.1 at a port the system chooses,
stopped by the test. ``DPFDI_SCREENSHOTS=DIR`` also saves the pictures of the README there.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, BrowserContext, Page, expect, sync_playwright

from dpfdi.hmi import add_user
from dpfdi.identify import IdentifiedModel
from dpfdi.store import Store

CHROMIUM = "/usr/bin/chromium"
ARGUMENTS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run"]

#: Generous waits [ms]: ten times what each step takes on an idle machine, or more.
SLOW = 1_200_000
STEP = 1_000_000

USERS = {"jsmith": ("operator", "operator-pass"), "chief": ("engineer", "engineer-pass")}


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory, model: IdentifiedModel) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("hmi")
    model.save(folder / "model.json")
    for name, (role, password) in USERS.items():
        add_user(folder / "users.toml", name, role, password)
    return {"folder": folder, "model": folder / "model.json", "users": folder / "users.toml"}


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    assert Path(CHROMIUM).exists(), "install Debian's chromium: apt-get install -y chromium"
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGUMENTS)
        yield launched
        launched.close()


@pytest.fixture()
def contexts(browser: Browser) -> Iterator[Any]:
    """New browser contexts (one per simulated user), closed after the test."""
    opened: list[BrowserContext] = []

    def open_context(**options: Any) -> BrowserContext:
        opened.append(browser.new_context(**options))
        return opened[-1]

    yield open_context
    for context in opened:
        context.close()


class Server:
    """A dpfdi process serving the station; its address is read from its output."""

    def __init__(self, arguments: list[Any], folder: Path, stream: str) -> None:
        self.log = folder / f"server-{time.monotonic_ns()}.log"
        handle = open(self.log, "w")
        command = [sys.executable, "-m", "dpfdi", *map(str, arguments)]
        self.process = subprocess.Popen(
            command, stdout=handle if stream == "stderr" else subprocess.PIPE,
            stderr=handle if stream == "stdout" else subprocess.PIPE, text=True)
        pipe = self.process.stdout if stream == "stdout" else self.process.stderr
        assert pipe is not None
        line = pipe.readline()
        found = re.search(r"http://127\.0\.0\.1:\d+", line)
        assert found, f"no address in {line!r}: {self.log.read_text()}"
        self.url = found.group(0)
        self._drain = threading.Thread(target=self._copy, args=(pipe, handle), daemon=True)
        self._drain.start()

    @staticmethod
    def _copy(pipe: Any, handle: Any) -> None:
        for line in pipe:
            handle.write(line)
            handle.flush()

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=1200)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def _login(context: BrowserContext, url: str, name: str) -> Page:
    page = context.new_page()
    page.goto(f"{url}/login?next=/alarms")
    page.fill("#username", name)
    page.fill("#password", USERS[name][1])
    page.click("#login-submit")
    expect(page.locator("#user-name")).to_contain_text(name, timeout=STEP)
    return page


def _record(db: Path) -> tuple[Any, ...]:
    """Everything an operator's request may change in the store."""
    with Store(db) as store:
        return (store.alarms(), store.transitions(), store.events(),
                store.load_state("commands"))


def _save(page: Page, name: str, folder: Path, selector: str | None = None) -> Path:
    path = folder / f"{name}.png"
    target = page.locator(selector) if selector else page
    target.screenshot(path=path)
    extra = os.environ.get("DPFDI_SCREENSHOTS")
    if extra:
        Path(extra).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(extra) / path.name)
    return path


def _dpfdi_alarms(db: Path) -> list[dict[str, Any]]:
    output = subprocess.run([sys.executable, "-m", "dpfdi", "alarms", "--db", str(db), "--all",
                             "--json"], capture_output=True, text=True, check=True).stdout
    return [json.loads(line) for line in output.splitlines()]


@pytest.fixture(scope="module")
def live(files: dict[str, Path]) -> Iterator[tuple[Server, Server, Path]]:
    """A simulated thruster supervised at six times real time, with two stations on its
    store: one served by the supervising process, one by ``dpfdi hmi`` beside it."""
    db = files["folder"] / "live.db"
    server = Server(["run", "--source", "sim:step", "--duration", 600, "--seed", 3,
                     "--fault", "ia_r:bias=400@90", "--model", files["model"], "--db", db,
                     "--confirmation", 10, "--speed", 6, "--hmi", "127.0.0.1:0",
                     "--users", files["users"]], files["folder"], "stderr")
    beside = Server(["hmi", "--db", db, "--users", files["users"], "--bind", "127.0.0.1:0"],
                    files["folder"], "stdout")
    yield server, beside, db
    beside.stop()
    server.stop()


def test_an_alarm_is_seen_refused_without_login_and_acknowledged_with_a_comment(
    live: tuple[Server, Server, Path], contexts: Any,
) -> None:
    server, beside, db = live
    anonymous = contexts().new_page()
    anonymous.goto(server.url + "/")
    expect(anonymous.locator("#alarm-summary")).to_have_class(re.compile("abnormal"),
                                                              timeout=SLOW)
    expect(anonymous.locator(".fault")).to_contain_text("ia_r", timeout=STEP)
    refused = anonymous.request.post(f"{server.url}/api/alarms/1/acknowledge",
                                     data={"comment": "anonymous"})
    assert refused.status == 403
    anonymous.goto(server.url + "/alarms")
    expect(anonymous.locator("#alarm-1 .state")).to_have_text("active-unacknowledged")
    assert anonymous.locator("#acknowledge").count() == 0
    expect(anonymous.locator("#readonly-note")).to_be_visible()

    watcher = contexts().new_page()  # on the station of another process, beside the run
    watcher.goto(beside.url + "/alarms")
    expect(watcher.locator("#alarm-1 .state")).to_have_text("active-unacknowledged")
    reader = contexts().new_page()  # a page without live content: only its header's summary
    reader.goto(server.url + "/configuration")
    expect(reader.locator("#alarm-summary")).to_have_text("1 standing, 1 unacknowledged")

    operator = _login(contexts(), server.url, "jsmith")
    operator.check("#alarm-1 input.select")
    operator.fill("#comment", "ia_r reads 400 A high; DP uses ia")
    operator.click("#acknowledge")
    expect(operator.locator("#alarm-1 .state")).to_have_text("active-acknowledged",
                                                             timeout=STEP)
    expect(watcher.locator("#alarm-1 .state")).to_have_text("active-acknowledged",
                                                            timeout=STEP)
    expect(anonymous.locator("#alarm-1 .state")).to_have_text("active-acknowledged",
                                                              timeout=STEP)
    expect(reader.locator("#alarm-summary")).to_have_text("1 standing, 0 unacknowledged",
                                                          timeout=STEP)

    listed = {a["id"]: a for a in _dpfdi_alarms(db)}
    assert listed[1]["state"] == "active-acknowledged"
    assert listed[1]["acknowledged_by"] == "jsmith"
    with Store(db) as store:
        transitions = [t for t in store.transitions(1) if t.operator == "jsmith"]
        events = [e for e in store.events(kind="alarm") if e.data.get("operator") == "jsmith"]
    assert [t.to_state.value for t in transitions] == ["active-acknowledged"]
    assert transitions[0].reason == "ia_r reads 400 A high; DP uses ia"
    assert events[0].data["role"] == "operator" and events[0].data["wall_time"]

    operator.goto(f"{server.url}/alarms/1")
    expect(operator.locator("#alarm-history")).to_contain_text("ia_r reads 400 A high")
    expect(operator.locator("#alarm-history")).to_contain_text("jsmith")
    operator.click("#acknowledge")  # from the alarm's own page: it is acknowledged already
    expect(operator.locator("#error-detail")).to_contain_text("already acknowledged")

    # an operator may not shelve: only an engineer
    token = operator.locator("input[name=csrf_token]").first.get_attribute("value")
    shelf = operator.request.post(f"{server.url}/api/alarms/1/shelve",
                                  data={"duration": 10, "comment": "x"},
                                  headers={"X-CSRF-Token": token or ""})
    assert shelf.status == 403


def test_a_shelved_alarm_leaves_the_list_and_returns_while_still_active(
    live: tuple[Server, Server, Path], contexts: Any,
) -> None:
    _, beside, db = live  # an action through a station beside the supervising process
    engineer = _login(contexts(), beside.url, "chief")
    expect(engineer.locator("#alarm-1")).to_be_visible(timeout=SLOW)
    engineer.check("#alarm-1 input.select")
    engineer.fill("#comment", "ia_r under repair")
    engineer.fill("#duration", "30")  # seconds of the supervisor's clock: 5 s at --speed 6
    engineer.click("#shelve")
    expect(engineer.locator("#hidden-alarms #alarm-1 .state")).to_have_text("shelved",
                                                                            timeout=STEP)
    assert engineer.locator("#active-alarms #alarm-1").count() == 0
    expect(engineer.locator("#active-alarms #alarm-1 .state")).to_have_text(
        "active-unacknowledged", timeout=SLOW)
    with Store(db) as store:
        reasons = [t.reason for t in store.transitions(1)]
        idle = store.load_state("idle-shelves")
    assert "shelved until" in " ".join(reasons) and "ia_r under repair" in " ".join(reasons)
    assert any(reason.startswith("shelf expired") for reason in reasons)
    assert not idle  # the station saw the supervisor running: the shelf was its to end


def test_the_trend_follows_the_running_supervisor(
    live: tuple[Server, Server, Path], contexts: Any,
) -> None:
    _, beside, _ = live
    page = contexts().new_page()
    page.goto(f"{beside.url}/trends?sensor=ia_r&window=60")
    expect(page.locator("#instrument-trend polyline[data-label='ia_r']")).to_have_count(1)
    first = page.locator("#trend-now").text_content()
    expect(page.locator("#trend-now")).not_to_have_text(first or "", timeout=STEP)


@pytest.fixture(scope="module")
def finished(files: dict[str, Path]) -> Iterator[tuple[Server, Path]]:
    """A finished run's store served by ``dpfdi hmi`` (sessions last 3 s)."""
    db = files["folder"] / "finished.db"
    subprocess.run([sys.executable, "-m", "dpfdi", "run", "--source", "sim:step", "--duration",
                    "240", "--seed", "2", "--fault", "ia_r:bias=400@90", "--model",
                    str(files["model"]), "--db", str(db), "--confirmation", "20"],
                   check=True, capture_output=True)
    server = Server(["hmi", "--db", db, "--users", files["users"], "--bind", "127.0.0.1:0",
                     "--session-lifetime", 3], files["folder"], "stdout")
    yield server, db
    server.stop()


def test_the_trend_of_the_faulted_sensor_shows_it_against_its_twin(
    finished: tuple[Server, Path], contexts: Any, files: dict[str, Path],
) -> None:
    server, db = finished
    page = contexts(viewport={"width": 1280, "height": 900}).new_page()
    page.goto(f"{server.url}/trends?sensor=ia_r&window=300")
    chart = page.locator("#instrument-trend")
    expect(chart.locator("polyline[data-label='ia_r']")).to_have_count(1)
    expect(chart.locator("polyline[data-label='ia (twin)']")).to_have_count(1)
    expect(page.locator("[id='test-twins:ia|ia_r'] .limit")).to_have_count(1)
    saved = _save(page, "trend-ia_r", files["folder"], "figure:has(#instrument-trend)")
    assert saved.stat().st_size > 10_000
    with Store(db) as store:
        raw = {v: {s.time: s.value for s in store.signals(variable=f"sensor:{v}")}
               for v in ("ia", "ia_r")}
    before = [raw["ia_r"][t] - raw["ia"][t] for t in raw["ia"] if 30 <= t < 85]
    after = [raw["ia_r"][t] - raw["ia"][t] for t in raw["ia"] if t >= 95]
    assert abs(sum(before) / len(before)) < 50 < 350 < sum(after) / len(after) < 450

    page.goto(server.url + "/")
    expect(page.locator(".fault")).to_contain_text("ia_r")
    expect(page.locator(".matrix td.abnormal")).to_have_count(6)
    _save(page, "overview", files["folder"])
    engineer = _login(contexts(viewport={"width": 1280, "height": 600}), server.url, "chief")
    engineer.check("#alarm-1 input.select")
    engineer.fill("#comment", "ia_r reads 400 A high; DP uses ia")
    _save(engineer, "alarms", files["folder"])


def test_the_journal_is_searched_and_exported(
    finished: tuple[Server, Path], contexts: Any,
) -> None:
    server, _ = finished
    page = contexts().new_page()
    page.goto(f"{server.url}/journal?kind=verdict")
    expect(page.locator("#journal tbody tr")).to_have_count(1)
    expect(page.locator("#journal")).to_contain_text("isolated ia_r")
    exported = page.request.get(f"{server.url}/journal.csv?sensor=ia_r")
    rows = list(csv.DictReader(io.StringIO(exported.text())))
    assert {"id", "time", "wall_time", "kind", "source", "sensor", "message", "data"} <= set(
        rows[0])
    assert all(row["wall_time"].endswith("Z") for row in rows)
    assert {row["kind"] for row in rows} >= {"evidence", "verdict", "alarm"}
    assert all("ia_r" in row["sensor"].split("|") for row in rows)
    page.goto(f"{server.url}/configuration")
    expect(page.locator("#isolability")).to_contain_text("ia_r")
    page.goto(f"{server.url}/alarms?sensor=ia_r&sort=time&descending=true")
    expect(page.locator("#active-alarms #alarm-1")).to_have_count(1)
    page.goto(f"{server.url}/alarms?sensor=n")
    expect(page.locator("#active-alarms #alarm-1")).to_have_count(0)
    assert page.goto(f"{server.url}/alarms?sort=colour").status == 400  # type: ignore


def test_bad_requests_are_refused_and_change_nothing(
    finished: tuple[Server, Path], contexts: Any,
) -> None:
    server, db = finished
    operator = _login(contexts(), server.url, "jsmith")
    token = operator.locator("#alarm-actions input[name=csrf_token]").get_attribute("value")
    assert token
    before = _record(db)
    unknown = operator.request.post(f"{server.url}/api/alarms/99/acknowledge",
                                    headers={"X-CSRF-Token": token})
    assert unknown.status == 404 and "no alarm 99" in unknown.json()["detail"]
    page = operator.goto(f"{server.url}/alarms/99")
    assert page is not None and page.status == 404
    expect(operator.locator("#error-detail")).to_have_text("no alarm 99")
    forged = operator.request.post(f"{server.url}/alarms/actions",
                                   form={"action": "acknowledge", "alarm_id": "1"})
    assert forged.status == 403 and "CSRF" in forged.text()
    assert forged.headers["x-frame-options"] == "DENY"
    assert "default-src 'self'" in forged.headers["content-security-policy"]
    wrong = operator.request.post(f"{server.url}/api/alarms/1/acknowledge",
                                  headers={"X-CSRF-Token": "forged"})
    assert wrong.status == 403
    assert _record(db) == before
    time.sleep(3.5)  # the session lifetime is 3 s
    expired = operator.request.post(f"{server.url}/api/alarms/1/acknowledge",
                                    headers={"X-CSRF-Token": token})
    assert expired.status == 401 and "expired" in expired.json()["detail"]
    assert _record(db) == before


def test_a_shelf_ends_by_the_wall_clock_when_no_supervisor_runs(
    finished: tuple[Server, Path], contexts: Any,
) -> None:
    server, db = finished
    engineer = _login(contexts(), server.url, "chief")
    engineer.check("#alarm-1 input.select")
    engineer.fill("#comment", "nuisance during the trial")
    engineer.fill("#duration", "2")
    engineer.click("#shelve")
    expect(engineer.locator("#hidden-alarms #alarm-1 .state")).to_have_text("shelved",
                                                                            timeout=STEP)
    expect(engineer.locator("#active-alarms #alarm-1 .state")).to_have_text(
        "active-unacknowledged", timeout=STEP)
    with Store(db) as store:
        assert all(c["action"] != "shelve" for c in store.load_state("commands", []))


def test_repeated_wrong_passwords_are_rate_limited(
    finished: tuple[Server, Path], contexts: Any,
) -> None:
    server, db = finished
    page = contexts().new_page()
    statuses = []
    for _ in range(6):
        page.goto(f"{server.url}/login")
        page.fill("#username", "jsmith")
        page.fill("#password", "wrong password")
        with page.expect_response(lambda r: r.url.endswith("/login")
                                  and r.request.method == "POST") as answer:
            page.click("#login-submit")
        statuses.append(answer.value.status)
    assert statuses == [401] * 5 + [429]
    with Store(db) as store:
        failed = [e for e in store.events(kind="access") if "failed login" in e.message]
    assert len(failed) == 5
