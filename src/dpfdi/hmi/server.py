"""Serving the operator station: in the foreground, or beside a supervising run."""

from __future__ import annotations

import threading
import time as clock

import uvicorn

from dpfdi.errors import ConfigError
from dpfdi.hmi.context import Station
from dpfdi.hmi.main import create_app

__all__ = ["BackgroundServer", "parse_bind", "serve"]

#: Where the station listens unless told otherwise: this machine only.
DEFAULT_BIND = "127.0.0.1:8080"


def parse_bind(text: str) -> tuple[str, int]:
    """``HOST:PORT`` → (host, port); :class:`ConfigError` naming what is wrong.

    >>> parse_bind("127.0.0.1:8080")
    ('127.0.0.1', 8080)
    """
    host, colon, port = text.rpartition(":")
    if not colon or not host:
        raise ConfigError(f"--bind {text!r}: expected HOST:PORT, e.g. {DEFAULT_BIND}")
    try:
        number = int(port)
    except ValueError:
        raise ConfigError(f"--bind {text!r}: the port must be a number") from None
    if not 0 <= number <= 65535:
        raise ConfigError(f"--bind {text!r}: the port must be 0 to 65535")
    return host.strip("[]"), number


def _server(hmi: Station, bind: str) -> uvicorn.Server:
    host, port = parse_bind(bind)
    config = uvicorn.Config(create_app(hmi), host=host, port=port, log_level="warning",
                            timeout_graceful_shutdown=1, lifespan="on")
    return uvicorn.Server(config)


def serve(hmi: Station, bind: str = DEFAULT_BIND) -> None:
    """Serve the station until interrupted."""
    _server(hmi, bind).run()


class BackgroundServer:
    """The station served from a thread of the supervising process."""

    def __init__(self, hmi: Station, bind: str = DEFAULT_BIND) -> None:
        self._server = _server(hmi, bind)
        self._thread = threading.Thread(target=self._server.run, name="dpfdi-hmi", daemon=True)

    def start(self, timeout: float = 30.0) -> None:
        """Start serving; returns once the port is open."""
        self._thread.start()
        deadline = clock.monotonic() + timeout
        while not self._server.started:
            if not self._thread.is_alive():
                config = self._server.config
                raise ConfigError(f"the operator station could not listen on {config.host}:"
                                  f"{config.port} (is the port in use?)")
            if clock.monotonic() > deadline:
                raise ConfigError("the operator station did not start in time")
            clock.sleep(0.05)

    def stop(self) -> None:
        """Stop serving and wait for the thread."""
        self._server.should_exit = True
        self._thread.join(timeout=10.0)

    @property
    def url(self) -> str:
        """The address the station answers on."""
        config = self._server.config
        sockets = [s for server in getattr(self._server, "servers", [])
                   for s in server.sockets]
        port = sockets[0].getsockname()[1] if sockets else config.port
        return f"http://{config.host}:{port}"
