"""Command-line edges of the OPC UA package.

``dpfdi sim-server`` and the live ``dpfdi run``.

Registered on the main application by :func:`register`; ``dpfdi run`` hands an
``opcua:`` source to :func:`run_opcua`.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from dpfdi.errors import ConfigError

__all__ = ["register", "run_opcua"]


def _quiet() -> None:
    """Keep asyncua's warnings out of the output (errors show)."""
    import logging

    logging.getLogger("asyncua").setLevel(logging.ERROR)


def register(app: typer.Typer, user_errors: Callable[[Any], Any]) -> None:
    """Add ``sim-server`` to ``app``."""

    @app.command("sim-server")
    @user_errors
    def sim_server(
        vessel: Annotated[bool, typer.Option(
            help="Serve the DP vessel's four thrusters (the only simulation served).")] = False,
        endpoint: Annotated[str, typer.Option(
            help="opc.tcp://HOST:PORT to listen on (port 0: any free port).")] = (
            "opc.tcp://127.0.0.1:4840"),
        weather: Annotated[str, typer.Option(help="calm, moderate or rough.")] = "moderate",
        speed: Annotated[float, typer.Option(help="Times real time (1: real time).")] = 1.0,
        duration: Annotated[float, typer.Option(help="Simulated time served [s].")] = 3600.0,
        seed: Annotated[int, typer.Option(help="Seed of the weather and the noise.")] = 0,
        fault: Annotated[list[str] | None, typer.Option(
            help="Fault from the start, T2.n:bias=0.05@600, repeatable.")] = None,
        certificate: Annotated[Path | None, typer.Option(
            help="Server certificate (DER or PEM): offers Basic256Sha256.")] = None,
        private_key: Annotated[Path | None, typer.Option(help="Its private key (PEM).")] = None,
        unencrypted: Annotated[bool, typer.Option(
            help="Also accept connections without security.")] = False,
        users: Annotated[Path | None, typer.Option(
            help="Users file as the operator station's (argon2 hashes, written by "
            "dpfdi hmi-user); without it, anonymous sessions.")] = None,
        thrusters: Annotated[str | None, typer.Option(
            help="Serve only these thrusters, e.g. T1,T2 (default: all four).")] = None,
        wait_for_client: Annotated[bool, typer.Option(
            help="Start the simulated time when a client first subscribes.")] = False,
        trusted_clients: Annotated[Path | None, typer.Option(
            help="Folder of the client certificates (or their CAs) accepted; without "
            "it, any client certificate.")] = None,
    ) -> None:
        """Serve the simulated vessel's instruments over OPC UA.

        Every instrument of every thruster is a variable ``ns=2;s=T1.ia`` with its
        SourceTimestamp, StatusCode and engineering units; the ``Vessel`` object's
        methods ``InjectFault("T2.n:bias=0.05")`` and ``ClearFault("T2.n")`` change
        the readings while it runs.
        """
        import asyncio

        from dpfdi.hmi.users import Users
        from dpfdi.opcua.simserver import SimulatedVessel, serve_vessel

        _quiet()
        if not vessel:
            raise ConfigError("sim-server: give --vessel (the DP vessel's four thrusters)")
        if not endpoint.startswith("opc.tcp://"):
            raise ConfigError(f"--endpoint {endpoint!r}: expected opc.tcp://HOST:PORT")
        names = tuple(n.strip() for n in thrusters.split(",") if n.strip()) if thrusters else None
        simulated = SimulatedVessel(duration, weather, seed, fault or [], names)
        accounts = Users.load(users) if users is not None else None

        def ready(url: str) -> None:
            sys.stdout.write(f"serving the simulated vessel on {url} at {speed:g}x real time\n")
            sys.stdout.flush()

        asyncio.run(serve_vessel(simulated, endpoint, speed=speed, certificate=certificate,
                                 private_key=private_key, unencrypted=unencrypted,
                                 users=accounts, on_ready=ready,
                                 wait_for_client=wait_for_client,
                                 trusted_clients=trusted_clients))


def run_opcua(
    source: str, supervisor: Any, plant: Any, names: tuple[str, ...], db: Path,
    config: Path | None, publish: str | None, duration: float | None, json_events: bool,
    *, hmi: str | None = None, users: Path | None = None,
) -> str:
    """Supervise ``opcua:URL`` live; return the summary line.

    ``json_events``: print each event as JSON when it is recorded; ``hmi``: serve
    the operator station at HOST:PORT (``users``: its users file) while supervising,
    the store committed every second of data.
    """
    import json

    from dpfdi.opcua.run import run_live

    def on_event(event: Any) -> None:
        if json_events:
            sys.stdout.write(json.dumps(event.to_dict()) + "\n")
            sys.stdout.flush()

    _quiet()
    url = source.removeprefix("opcua:")
    where = str(config) if config is not None else "the default configuration"

    def ready(published: str | None) -> None:
        line = f"supervising {url}" + (f", publishing on {published}" if published else "")
        sys.stdout.write(line + "\n")
        sys.stdout.flush()

    with _station(db, config, users, hmi) as running:
        summary = run_live(url, supervisor, plant, names, db, where=where, publish=publish,
                           duration=duration, on_event=on_event, on_ready=ready,
                           checkpoint_period=1.0 if hmi else 10.0)
        running.clear()
    return (f"{summary.samples} live samples, {summary.events} events, "
            f"{summary.connections} connections; store {db}")


@contextmanager
def _station(db: Path, config: Path | None, users: Path | None,
             bind: str | None) -> Iterator[threading.Event]:
    """Serve the operator station of ``db`` while the block supervises (``bind``: HOST:PORT).

    Yields the event that says supervision runs; the station stops with the block.
    """
    running = threading.Event()
    running.set()
    if bind is None:
        yield running
        return
    from dpfdi.cli_hmi import open_station
    from dpfdi.hmi import BackgroundServer
    from dpfdi.store.sqlite import Store

    with Store(db):  # the station opens the store: it exists before the first sample
        pass
    server = BackgroundServer(open_station(db, config, users, running=running.is_set), bind)
    server.start()
    sys.stderr.write(f"operator station on {server.url}\n")
    sys.stderr.flush()
    try:
        yield running
    finally:
        server.stop()
