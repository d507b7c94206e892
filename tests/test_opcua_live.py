"""The live loop over OPC UA in real processes on 127.0.0.1.

``dpfdi sim-server`` serves the simulated vessel (20 times faster than real time,
from the first subscription on, so that each run sees the same samples),
``dpfdi run --source opcua:… --publish …`` supervises two of its thrusters over
Basic256Sha256 Sign & Encrypt with a user name, the simulator's certificate pinned
and trust lists of client certificates on both servers, and an asyncua client plays
the DP controller and the alarm system. Every server binds to an ephemeral port and
every process is stopped by the test.
"""

from __future__ import annotations

import asyncio
import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

from dpfdi.hmi.users import add_user
from dpfdi.identify import IdentifiedModel
from dpfdi.opcua.security import make_certificate
from dpfdi.store.sqlite import Store

SPEED = "20"
#: Seconds of silence that are a lost link (wall clock).
TIMEOUT = 10.0
#: Wall-clock limits, only reached on a failure: generous, the machine may be busy.
STARTUP = 1200.0
PHASE = 1200.0


class Process:
    """A dpfdi process whose standard output is read line by line."""

    def __init__(self, *args: str | Path) -> None:
        self.popen = subprocess.Popen(
            [sys.executable, "-m", "dpfdi", *map(str, args)], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self.errors: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._read_errors, daemon=True).start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.put(line)

    def _read_errors(self) -> None:  # drained, or a full pipe would stop the process
        assert self.popen.stderr is not None
        for line in self.popen.stderr:
            self.errors.append(line)

    def wait_for(self, pattern: str, timeout: float = STARTUP) -> re.Match[str]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                if self.popen.poll() is not None:
                    break
                continue
            self.seen.append(line)
            found = re.search(pattern, line)
            if found:
                return found
        raise AssertionError(f"no line matching {pattern!r}: {self.seen} {self.errors}")

    def stop(self, number: int = signal.SIGTERM) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(number)
            try:
                self.popen.wait(timeout=1200)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()


@pytest.fixture
def processes() -> Iterator[list[Process]]:
    started: list[Process] = []
    yield started
    for process in started:
        process.stop(signal.SIGKILL)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory, model: IdentifiedModel) -> dict[str, Path]:
    """Model, certificates, users and the vessel's configuration."""
    folder = tmp_path_factory.mktemp("opcua")
    paths = {name: folder / name for name in (
        "model.json", "dpfdi.der", "dpfdi.pem", "sim.der", "sim.pem", "client.der",
        "client.pem", "sim-users.toml", "bridge-users.toml", "password.txt")}
    model.save(paths["model.json"])
    make_certificate(paths["dpfdi.der"], paths["dpfdi.pem"], "urn:dpfdi:supervisor")
    make_certificate(paths["sim.der"], paths["sim.pem"], "urn:dpfdi:simulated-vessel")
    make_certificate(paths["client.der"], paths["client.pem"], "urn:dpfdi:test-client")
    add_user(paths["sim-users.toml"], "dpfdi", "operator", "plc-secret")
    add_user(paths["bridge-users.toml"], "dpo", "operator", "bridge-secret")
    paths["password.txt"].write_text("plc-secret\n")
    # Trust lists: the simulator trusts dpfdi and the test's client; dpfdi's server the client.
    for folder, trusted in (("sim-trusts", ("dpfdi.der", "client.der")),
                            ("dpfdi-trusts", ("client.der",))):
        paths[folder] = tmp_path_factory.mktemp(folder)
        for name in trusted:
            (paths[folder] / name).write_bytes(paths[name].read_bytes())
    return paths


def configuration(site: dict[str, Path], path: Path, adaptation: float = 60.0,
                  timeout: float = TIMEOUT, nodes: dict[str, str] | None = None,
                  **opcua: Any) -> Path:
    """The default thruster with two thrusters of the vessel, read over OPC UA.

    The simulator's certificate is pinned; dpfdi's server trusts the test's client.

    The communication timeout is longer than the shipped 2 s: on a busy machine a
    simulator that gets no processor for seconds is not a lost link. T1's armature
    current is mapped by its browse path, the others by the NodeId template.
    """
    nodes = {"T1.ia": "/2:Vessel/2:T1/2:ia", **(nodes or {})}
    table = {
        "node_template": "ns=2;s={thruster}.{instrument}",
        "certificate": str(site["dpfdi.der"]), "private_key": str(site["dpfdi.pem"]),
        "user": "dpfdi", "password_file": str(site["password.txt"]),
        "publish_users": str(site["bridge-users.toml"]),
        "publish_trusted_clients": str(site["dpfdi-trusts"]),
        "server_certificate": str(site["sim.der"]), **opcua,
    }
    text = subprocess.run([sys.executable, "-m", "dpfdi", "config", "init", str(path)],
                          capture_output=True, text=True, check=True)
    assert text.returncode == 0
    lines = "\n".join(f"{key} = {json.dumps(value)}" for key, value in table.items())
    text = path.read_text().replace("communication_timeout = 2.0",
                                    f"communication_timeout = {timeout}")
    path.write_text(text + '\n[vessel]\nthrusters = ["T1", "T2"]\n\n'
                    f"[tracking]\nadaptation_time = {adaptation}\n\n[opcua]\n" + lines
                    + "\n\n[opcua.nodes]\n"
                    + "".join(f"{json.dumps(k)} = {json.dumps(v)}\n" for k, v in nodes.items()))
    return path


def sim_server(site: dict[str, Path], processes: list[Process], port: int = 0,
               duration: float = 3000.0) -> tuple[Process, str]:
    process = Process("sim-server", "--vessel", "--endpoint", f"opc.tcp://127.0.0.1:{port}",
                      "--speed", SPEED, "--duration", f"{duration:g}", "--thrusters", "T1,T2",
                      "--wait-for-client", "--certificate", site["sim.der"],
                      "--private-key", site["sim.pem"], "--users", site["sim-users.toml"],
                      "--trusted-clients", site["sim-trusts"])
    processes.append(process)
    return process, process.wait_for(r"on (opc\.tcp://\S+)").group(1)


def supervise(site: dict[str, Path], processes: list[Process], url: str, config: Path,
              db: Path, *options: str) -> tuple[Process, str]:
    process = Process("run", "--source", f"opcua:{url}", "--config", config, "--model",
                      site["model.json"], "--db", db, "--confirmation", "5",
                      "--publish", "opc.tcp://127.0.0.1:0", *options)
    processes.append(process)
    return process, process.wait_for(r"publishing on (opc\.tcp://\S+)").group(1)


async def connect(url: str, site: dict[str, Path], user: str, password: str) -> Any:
    client = Client(url, timeout=STARTUP, watchdog_intervall=10.0)  # tolerant of a busy machine
    client.application_uri = "urn:dpfdi:test-client"
    await client.set_security(SecurityPolicyBasic256Sha256, str(site["client.der"]),
                              str(site["client.pem"]))
    client.set_user(user)
    client.set_password(password)
    await client.connect()
    return client


async def until(condition: Callable[[], Any], timeout: float, what: str) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = await condition()
        if value:
            return value
        await asyncio.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def dpfdi(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "dpfdi", *map(str, args)],
                          capture_output=True, text=True, timeout=1200)


#: Fault times at which a bias on T2.n after 600 s of adaptation is isolated (by replay).
FAULT_TIMES = (800.0, 850.0, 900.0, 1000.0, 1100.0, 1200.0)


class Alarms:
    """Condition events received by a client."""

    def __init__(self) -> None:
        self.events: list[Any] = []

    def event_notification(self, event: Any) -> None:
        self.events.append(event)

    def status_change_notification(self, status: Any) -> None:
        pass


def test_live_loop_fault_alarm_event_good_twin_and_acknowledgment_in_the_store(
    site: dict[str, Path], processes: list[Process], tmp_path: Path,
) -> None:
    _, source = sim_server(site, processes)
    db = tmp_path / "live.db"
    # Adapted on 600 s of station keeping, as tests/test_station_keeping.py does.
    config = configuration(site, tmp_path / "vessel.toml", adaptation=600.0)
    run, published = supervise(site, processes, source, config, db, "--hmi", "127.0.0.1:0")
    station = _wait(lambda: next((m.group(1) for line in run.errors
                                  if (m := re.search(r"operator station on (http://\S+)", line))),
                                 None), STARTUP, "the operator station")

    async def scenario() -> dict[str, Any]:
        bridge = await connect(published, site, "dpo", "bridge-secret")
        plc = await connect(source, site, "dpfdi", "plc-secret")
        try:
            state = bridge.get_node("ns=2;s=T2.State")
            await until(lambda: _equals(state, "supervising"), PHASE, "T2 supervising")
            await until(lambda: _adapted(db), PHASE, "the models adapted to station keeping")
            alarms = Alarms()
            subscription = await bridge.create_subscription(100, alarms)
            await subscription.subscribe_events(
                bridge.nodes.server, bridge.get_node(ua.ObjectIds.AlarmConditionType))
            vessel = plc.get_node("ns=2;s=Vessel")
            # At a sample time still to come: the supervisor may lag behind the simulator.
            now = await plc.get_node("ns=2;s=Vessel.SimulationTime").read_value()
            start = next(t for t in FAULT_TIMES if t >= now + 20.0)
            await vessel.call_method("2:InjectFault", f"T2.n:bias=0.05@{start:g}")

            async def raised() -> Any:
                return next((e for e in alarms.events if e.SourceName == "T2.n"
                             and getattr(e, "ActiveState/Id")), None)

            event = await until(raised, PHASE, "the alarm event of T2.n")
            speed = await bridge.get_node("ns=2;s=T2.shaft_speed").read_data_value()
            origin = await bridge.get_node("ns=2;s=T2.shaft_speed.Origin").read_value()
            fault = await bridge.get_node("ns=2;s=T2.IsolatedFault.Sensor").read_value()
            condition = bridge.get_node(event.NodeId)
            await condition.call_method(
                ua.NodeId(ua.ObjectIds.AcknowledgeableConditionType_Acknowledge),
                ua.Variant(event.EventId, ua.VariantType.ByteString),
                ua.LocalizedText("speed pick-up replaced"))

            async def acknowledged() -> Any:
                return next((e for e in alarms.events if e.NodeId == event.NodeId
                             and getattr(e, "AckedState/Id")), None)

            acked = await until(acknowledged, PHASE, "the acknowledged condition's event")
            return {"event": event, "speed": speed, "origin": origin, "fault": fault,
                    "acked": acked}
        finally:
            await bridge.disconnect()
            await plc.disconnect()

    seen = asyncio.run(scenario())
    event = seen["event"]
    assert "n" in event.Message.Text and event.Severity == 800
    assert not getattr(event, "AckedState/Id")
    assert seen["fault"] == "n"
    assert seen["speed"].StatusCode.is_good() and seen["origin"] == "n_r"
    assert seen["acked"].ClientUserId == "dpo"
    with urllib.request.urlopen(f"{station}/api/alarms", timeout=1200) as answer:
        shown = json.load(answer)  # the operator station of the live run
    assert [a["acknowledged_by"] for a in shown if (a["source"], a["sensor"]) == ("T2", "n")] == [
        "dpo"]
    run.stop()
    assert run.popen.returncode == 0, run.errors
    listed = [json.loads(line) for line in dpfdi("alarms", "--db", db, "--all",
                                                 "--json").stdout.splitlines()]
    alarm = next(a for a in listed if (a["source"], a["sensor"]) == ("T2", "n"))
    assert alarm["kind"] == "sensor-fault" and alarm["acknowledged_by"] == "dpo"
    with Store(db) as store:
        notes = [e.data.get("comment") for e in store.events(kind="alarm")
                 if e.data.get("operator") == "dpo"]
        verdicts = [(v.source, v.faulty_device) for v in store.verdicts()]
    assert notes == ["speed pick-up replaced"]
    assert verdicts == [("T2", "n")]


async def _equals(node: Any, expected: Any) -> bool:
    return bool(await node.read_value() == expected)


async def _adapted(db: Path) -> bool:
    with Store(db) as store:
        adapted = {e.source for e in store.events(kind="identification")
                   if "adapted" in e.message}
    return adapted == {"T1", "T2"}


def _communication_alarms(db: Path) -> list[Any]:
    with Store(db) as store:
        return [a for a in store.alarms() if a.kind == "communication-loss"]


def _phases(db: Path) -> dict[str, str]:
    with Store(db) as store:
        states = [e for e in store.events(kind="state")]
    return {e.source: str(e.data.get("state")) for e in states}


def _wait(check: Callable[[], Any], timeout: float, what: str) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.3)
    raise AssertionError(f"timed out waiting for {what}")


#: How long the source server stays away [s, wall clock].
OUTAGE = 30.0


def test_a_30_s_outage_is_one_link_alarm_and_kill_9_during_it_loses_nothing(
    site: dict[str, Path], processes: list[Process], tmp_path: Path,
) -> None:
    """The source server stops for 30 s; dpfdi run is killed (-9) and restarted meanwhile.

    The two acceptance runs overlap: the restart happens while the link is down.
    """
    sim, source = sim_server(site, processes)
    port = int(source.rsplit(":", 1)[1])
    db = tmp_path / "live.db"
    config = configuration(site, tmp_path / "vessel.toml", reconnect_max=2.0)
    run, _ = supervise(site, processes, source, config, db)
    _wait(lambda: _phases(db) == {"T1": "supervising", "T2": "supervising"}, PHASE,
          "both thrusters supervising")
    sim.stop()
    stopped = time.monotonic()
    lost = _wait(lambda: [a for a in _communication_alarms(db) if a.active], PHASE,
                 "the communication-loss alarm")
    run.stop(signal.SIGKILL)
    with Store(db) as store:
        before = [(e.id, e.kind, e.source, e.message) for e in store.events()]
    processes.remove(run)
    supervise(site, processes, source, config, db)
    time.sleep(max(0.0, stopped + OUTAGE - time.monotonic()))
    processes.remove(sim)
    sim_server(site, processes, port)
    _wait(lambda: not any(a.active for a in _communication_alarms(db)), PHASE,
          "the communication-loss alarm to return")
    _wait(lambda: _phases(db) == {"T1": "supervising", "T2": "supervising"}, PHASE,
          "supervision to resume after the safe check")
    alarms = _communication_alarms(db)
    assert [(a.id, a.source, a.key) for a in alarms] == [
        (lost[0].id, source, f"{source}/communication-loss")]  # one for the link
    assert alarms[0].message.startswith(f"{source}: no sample for {TIMEOUT:g} s")
    assert alarms[0].state.value == "returned-unacknowledged"
    with Store(db) as store:
        assert store.verdicts() == []
        assert [a.kind for a in store.alarms()] == ["communication-loss"]
        changes = [e.message for e in store.events(kind="alarm")]
        after = [(e.id, e.kind, e.source, e.message) for e in store.events()]
        started = [e for e in store.events(kind="state") if e.data.get("previous") == "identifying"]
        resumed = {e.source for e in store.events(kind="state")
                   if "communication restored" in e.message}
    assert changes == [f"{source}: no sample for {TIMEOUT:g} s",
                       f"{source}: samples arrive again"]
    assert after[:len(before)] == before  # kill -9 lost no event
    assert len(started) == 2  # each thruster started once: the restart resumed its supervisor
    assert resumed == {"T1", "T2"}


@pytest.mark.parametrize("change, expected", [
    ({"nodes": {"T2.n": "ns=2;s=T2.speed"}}, r"instrument T2\.n: node ns=2;s=T2\.speed: does "
     r"not exist"),
    ({"nodes": {"T1.ia": "i=2261"}}, r"instrument T1\.ia: node i=2261: holds a String scalar"),
    ({"password_file": "WRONG"}, r"refused the session \(BadUserAccessDenied\) for user "
     r"'dpfdi'"),
])
def test_bad_configuration_is_one_line_naming_the_instrument_and_node_exit_2(
    site: dict[str, Path], processes: list[Process], tmp_path: Path, change: dict[str, Any],
    expected: str,
) -> None:
    _, source = sim_server(site, processes, duration=60.0)  # never served: refused first
    opcua: dict[str, Any] = {}
    if "password_file" in change:
        wrong = tmp_path / "wrong.txt"
        wrong.write_text("not-the-password\n")
        opcua["password_file"] = str(wrong)
    config = configuration(site, tmp_path / "vessel.toml", nodes=change.get("nodes"), **opcua)
    result = subprocess.run(
        [sys.executable, "-m", "dpfdi", "run", "--source", f"opcua:{source}", "--config",
         str(config), "--model", str(site["model.json"]), "--db", str(tmp_path / "x.db")],
        capture_output=True, text=True, timeout=1200, env={**os.environ, "COLUMNS": "200"})
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and re.search(expected, lines[0]), result.stderr
    assert "Traceback" not in result.stderr
