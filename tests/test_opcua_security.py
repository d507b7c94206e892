"""Trust both ways over Basic256Sha256, with real certificates made in a folder.

A server with a trust list accepts only the clients whose certificates it holds;
the source with a pinned server certificate connects only to the server that
presents it. Every server binds to 127.0.0.1 on an ephemeral port, in this
process, and stops with the test.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

from dpfdi.configuration.opcua import OpcUaSection
from dpfdi.errors import ConfigError, SessionRefused
from dpfdi.hmi.users import Users, add_user
from dpfdi.opcua.align import Reading
from dpfdi.opcua.publisher import Publisher
from dpfdi.opcua.security import make_certificate
from dpfdi.opcua.simserver import SimulatedVessel, serve_vessel
from dpfdi.opcua.source import OpcUaSource

#: Servers and clients on sockets: left to ``make test``, as every OPC UA test.
pytestmark = pytest.mark.slow

#: Wall-clock limit of a scenario, only reached on a failure.
LIMIT = 1200.0


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Certificates of dpfdi, the simulator, a bridge client and a rogue client.

    ``trusted-by-dpfdi`` holds the bridge's; ``trusted-by-sim`` holds dpfdi's, and not
    that of another dpfdi installation (``stranger``).
    """
    folder = tmp_path_factory.mktemp("pki")
    paths: dict[str, Path] = {}
    for name, uri in (("dpfdi", "urn:dpfdi:supervisor"), ("sim", "urn:dpfdi:simulated-vessel"),
                      ("bridge", "urn:dpfdi:bridge"), ("rogue", "urn:dpfdi:rogue"),
                      ("stranger", "urn:dpfdi:supervisor")):
        paths[name], paths[f"{name}-key"] = folder / f"{name}.der", folder / f"{name}.pem"
        make_certificate(paths[name], paths[f"{name}-key"], uri)
    for trusted, by in (("bridge", "dpfdi"), ("dpfdi", "sim")):
        paths[f"trusted-by-{by}"] = folder / f"trusted-by-{by}"
        paths[f"trusted-by-{by}"].mkdir()
        (paths[f"trusted-by-{by}"] / f"{trusted}.der").write_bytes(paths[trusted].read_bytes())
    return paths


async def _client(url: str, pki: dict[str, Path], name: str) -> Client:
    client = Client(url, timeout=LIMIT)
    client.application_uri = f"urn:dpfdi:{name}"
    await client.set_security(SecurityPolicyBasic256Sha256, str(pki[name]), str(pki[f"{name}-key"]))
    client.set_user("dpo")
    client.set_password("bridge-secret")
    await client.connect()
    return client


def test_dpfdi_s_server_accepts_only_the_clients_of_its_trust_list(
    pki: dict[str, Path], tmp_path: Path,
) -> None:
    add_user(tmp_path / "users.toml", "dpo", "operator", "bridge-secret")
    publisher = Publisher("opc.tcp://127.0.0.1:0", {"T1": ("shaft_speed",)}, ["ia", "n"],
                          lambda alarm_id, operator, comment: None,
                          certificate=pki["dpfdi"], private_key=pki["dpfdi-key"],
                          users=Users.load(tmp_path / "users.toml"),
                          trusted_clients=pki["trusted-by-dpfdi"])

    async def scenario() -> tuple[Any, str]:
        url = await publisher.start()
        try:
            bridge = await _client(url, pki, "bridge")
            try:
                state = await bridge.get_node("ns=2;s=T1.State").read_value()
            finally:
                await bridge.disconnect()
            with pytest.raises(ua.UaStatusCodeError) as refused:
                rogue = await _client(url, pki, "rogue")
                await rogue.disconnect()
            return state, type(refused.value).__name__
        finally:
            await publisher.stop()

    state, refusal = asyncio.run(asyncio.wait_for(scenario(), LIMIT))
    assert state == ""
    assert refusal == "BadCertificateUntrusted"


def test_a_trust_list_needs_the_server_s_certificate_and_a_folder_of_certificates(
    pki: dict[str, Path], tmp_path: Path,
) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    for certificate, folder, expected in (
            (pki["dpfdi"], empty, r"no certificate \(\.der or \.pem\) in the folder"),
            (pki["dpfdi"], tmp_path / "missing", r"no such folder of trusted client"),
            (None, pki["trusted-by-dpfdi"], r"needs the server's own certificate")):
        with pytest.raises(ConfigError, match=expected):  # at once, before serving
            Publisher("opc.tcp://127.0.0.1:0", {"T1": ("shaft_speed",)}, ["ia"],
                      lambda alarm_id, operator, comment: None, certificate=certificate,
                      private_key=pki["dpfdi-key"] if certificate else None,
                      unencrypted=certificate is None, trusted_clients=folder)


def _section(pki: dict[str, Path], client: str = "dpfdi", **changes: Any) -> OpcUaSection:
    return OpcUaSection(node_template="ns=2;s={thruster}.{instrument}",
                        certificate=str(pki[client]), private_key=str(pki[f"{client}-key"]),
                        anonymous=True, **changes)


async def _against_the_simulator(pki: dict[str, Path], section: OpcUaSection) -> list[Reading]:
    """Run the source against a simulator that trusts dpfdi's certificate only."""
    readings: list[Reading] = []
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    simulator = asyncio.create_task(serve_vessel(
        SimulatedVessel(60.0, thrusters=("T1",)), "opc.tcp://127.0.0.1:0",
        certificate=pki["sim"], private_key=pki["sim-key"], on_ready=ready.set_result,
        trusted_clients=pki["trusted-by-sim"]))
    stop = asyncio.Event()

    def received(batch: list[Reading]) -> None:
        readings.extend(batch)
        if len(readings) >= 10:
            stop.set()

    try:
        url = await ready
        source = OpcUaSource(url, section, {"T1.n": "ns=2;s=T1.n"}, 0.1, "vessel.toml",
                             received)
        await source.run(stop)
    finally:
        simulator.cancel()
        await asyncio.gather(simulator, return_exceptions=True)
    return readings


def _run(scenario: Callable[[], Awaitable[Any]]) -> Any:
    async def limited() -> Any:
        return await asyncio.wait_for(scenario(), LIMIT)

    return asyncio.run(limited())


def test_the_source_reads_the_server_whose_certificate_it_pins(pki: dict[str, Path]) -> None:
    readings = _run(lambda: _against_the_simulator(
        pki, _section(pki, server_certificate=str(pki["sim"]))))
    assert len(readings) >= 10 and {r.instrument for r in readings} == {"T1.n"}


@pytest.mark.parametrize("client, pinned, expected", [
    ("dpfdi", "rogue", r"vessel\.toml: opcua\.server_certificate: .*rogue\.der: the server at "
     r"opc\.tcp://127\.0\.0\.1:\d+ presents another certificate \(SHA-256 [0-9a-f]{16}, pinned "
     r"[0-9a-f]{16}\)"),
    ("stranger", None, r"the server refused the session \(BadCertificateUntrusted\) for "
     r"anonymous with security Basic256Sha256/SignAndEncrypt and certificate .*stranger\.der"),
])
def test_the_source_refuses_another_server_and_is_refused_when_not_trusted(
    pki: dict[str, Path], client: str, pinned: str | None, expected: str,
) -> None:
    section = _section(pki, client, server_certificate=str(pki[pinned]) if pinned else None)
    with pytest.raises(SessionRefused, match=expected):
        _run(lambda: _against_the_simulator(pki, section))
