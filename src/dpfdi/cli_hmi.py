"""Command-line commands of the operator station: ``hmi`` and ``hmi-user``.

Registered on the main application by :func:`register`; ``dpfdi run --hmi`` serves
the same station from the supervising process through :func:`open_station`.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from dpfdi.errors import ConfigError

__all__ = ["LIVE_COMMIT_PERIOD", "REPLAY_COMMIT_SAMPLES", "open_station", "register",
           "station_beside"]

console = Console()

#: A session ends after this long without a request [s] (one watch).
SESSION_LIFETIME = 8 * 3600.0


def open_station(
    db: Path, config: Path | None, users: Path | None, *,
    session_lifetime: float = SESSION_LIFETIME, running: Callable[[], bool] | None = None,
) -> Any:
    """The operator station of the store ``db`` with the plant of ``config``."""
    from dpfdi.configuration import default_config, load_config
    from dpfdi.configuration.files import example_text
    from dpfdi.hmi import Station, Users

    if not session_lifetime > 0:
        raise ConfigError(f"--session-lifetime {session_lifetime:g}: must be positive")
    plant = load_config(config) if config is not None else default_config()
    text = config.read_text(encoding="utf-8") if config is not None else example_text("thruster")
    people = Users.load(users) if users is not None else Users()
    return Station(db, plant, text, people, session_lifetime=session_lifetime,
                   running=running or (lambda: False))


def register(app: typer.Typer, user_errors: Callable[[Any], Any]) -> None:
    """Add the operator station's commands to ``app``."""

    @app.command("hmi")
    @user_errors
    def hmi_command(
        db: Annotated[Path, typer.Option(help="SQLite store of a run (dpfdi run --db).")],
        config: Annotated[Path | None, typer.Option(help="Configuration file (TOML).")] = None,
        users: Annotated[Path | None, typer.Option(
            help="Users file (dpfdi hmi-user); without it the station is read-only.")] = None,
        bind: Annotated[str, typer.Option(
            help="HOST:PORT to listen on (port 0: any free port).")] = "127.0.0.1:8080",
        session_lifetime: Annotated[float, typer.Option(
            help="A session ends after this long without use [s].")] = SESSION_LIFETIME,
    ) -> None:
        """Serve the operator station (overview, alarms, trends, journal) for a store.

        It reads the store, so it runs beside a supervising ``dpfdi run`` or after it.
        """
        from dpfdi.hmi import BackgroundServer

        station = open_station(db, config, users, session_lifetime=session_lifetime)
        server = BackgroundServer(station, bind)
        server.start()
        console.print(f"operator station on {server.url} (store {db}); Ctrl-C to stop",
                      soft_wrap=True, highlight=False)
        sys.stdout.flush()
        try:
            _wait_for_stop()
        finally:
            server.stop()

    @app.command("hmi-user")
    @user_errors
    def hmi_user_command(
        users: Annotated[Path, typer.Argument(help="Users file (created if missing).")],
        name: Annotated[str, typer.Argument(help="User name.")],
        role: Annotated[str, typer.Option(
            help="operator (acknowledges) or engineer (also shelves).")] = "operator",
        password_stdin: Annotated[bool, typer.Option(
            help="Read the password from standard input.")] = False,
    ) -> None:
        """Add a user to the operator station's users file (argon2 hash, no password kept)."""
        from dpfdi.hmi import add_user

        if password_stdin:
            password = sys.stdin.readline().rstrip("\n")
        else:
            password = typer.prompt("password", hide_input=True, confirmation_prompt=True)
        user = add_user(users, name, role, password)
        console.print(f"{users}: {user.name} ({user.role.value})", soft_wrap=True)


#: Wall-clock time between two commits of a run that serves the station [s] (its
#: checkpoints stay those of any run: every 600 samples, or every commit of a replay).
LIVE_COMMIT_PERIOD = 0.5

#: Samples between two commits of a replay as fast as possible that serves the station.
REPLAY_COMMIT_SAMPLES = 100


@contextmanager
def station_beside(db: Path, config: Path | None, users: Path | None,
                   bind: str | None) -> Iterator[None]:
    """Serve the station of ``db`` while the block supervises it (``bind`` None: don't).

    After the block ends normally the station keeps serving the store until Ctrl-C or
    SIGTERM; an error in the block stops it at once.
    """
    if bind is None:
        yield
        return
    from dpfdi.hmi import BackgroundServer

    running = threading.Event()
    running.set()
    station = open_station(db, config, users, running=running.is_set)
    server = BackgroundServer(station, bind)
    server.start()
    sys.stderr.write(f"operator station on {server.url}\n")
    sys.stderr.flush()
    try:
        yield
        running.clear()
        sys.stderr.write(f"supervision finished; the operator station on {server.url} "
                         "serves the store until Ctrl-C\n")
        sys.stderr.flush()
        _wait_for_stop()
    finally:
        server.stop()


def _wait_for_stop() -> None:
    """Block until Ctrl-C or SIGTERM."""
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
