"""What every page of the operator station shares: the store, the plant, users, sessions.

The request helpers render a page whole, or only its live part when the page's script
asks for it after a change in the store (header ``X-Fragment``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

from fastapi import HTTPException, Request
from fastapi.responses import HTMLResponse
from fastapi.templating import Jinja2Templates

from dpfdi.application.commands import supervisor_running
from dpfdi.errors import ConfigError
from dpfdi.hmi.security import LoginLimiter, Session, Sessions, check_csrf
from dpfdi.hmi.users import Users
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.alarms import AlarmState

__all__ = ["Station", "TEMPLATES", "station"]

TEMPLATES = Jinja2Templates(directory=str(files("dpfdi.hmi") / "templates"))

#: The pages of the navigation bar: path and title.
PAGES = (("/", "Overview"), ("/alarms", "Alarms"), ("/trends", "Trends"),
         ("/journal", "Journal"), ("/configuration", "Configuration"))


@dataclass
class Station:
    """The operator station's settings and shared state.

    ``config`` is the plant configuration (:class:`~dpfdi.configuration.PlantConfig`)
    and ``config_text`` its TOML text; ``running`` says whether this process supervises
    the store right now (``dpfdi run --hmi``).
    """

    db: Path
    config: Any
    config_text: str
    users: Users
    session_lifetime: float = 8 * 3600.0
    running: Callable[[], bool] = field(default=lambda: False)
    sessions: Sessions = field(init=False)
    limiter: LoginLimiter = field(default_factory=LoginLimiter)

    def __post_init__(self) -> None:
        if not Path(self.db).exists():
            raise ConfigError(f"{self.db}: no such store; run `dpfdi run --db {self.db}` first")
        self.sessions = Sessions(self.session_lifetime)
        self.system = self.config.system()
        self.units = {i.name: i.unit for i in self.config.instruments}

    @contextmanager
    def store(self) -> Iterator[Store]:
        """The store, opened for one request."""
        with Store(self.db) as store:
            yield store

    def live(self, store: Store) -> bool:
        """Whether a supervisor is running on the store (this process or another)."""
        return self.running() or supervisor_running(store)

    def session(self, request: Request) -> Session | None:
        """The request's session, or ``None`` (an expired one counts as none)."""
        return self.sessions.lookup(request)[0]

    def actor(self, request: Request, submitted_csrf: str | None,
              engineer_only: bool) -> Session:
        """The session allowed to change something, or the HTTP error that says why not."""
        session, expired = self.sessions.lookup(request)
        if session is None:
            if expired:
                raise HTTPException(401, "your session has expired: log in again")
            raise HTTPException(403, "read-only: log in as an operator to act on alarms")
        check_csrf(request, session.csrf, submitted_csrf)
        if not session.user.may(engineer_only):
            raise HTTPException(403, f"{session.user.name} is an operator: only an engineer "
                                     "may shelve or take an alarm out of service")
        return session

    def render(self, request: Request, page: str, status_code: int = 200,
               **context: Any) -> HTMLResponse:
        """The page ``page`` (``templates/parts/PAGE.html`` inside the frame)."""
        session = self.session(request)
        with self.store() as store:
            summary = alarm_summary(store)
        values = {"request": request, "session": session, "pages": PAGES, "summary": summary,
                  "page": page, "part": f"parts/{page}.html", **context}
        name = values["part"] if request.headers.get("x-fragment") else "base.html"
        return TEMPLATES.TemplateResponse(request, name, values, status_code=status_code)


def alarm_summary(store: Store) -> dict[str, int]:
    """How many alarms stand and how many of them wait for an acknowledgment."""
    standing = store.alarms(standing_only=True)
    waiting = [a for a in standing if a.state is not AlarmState.ACKNOWLEDGED]
    return {"standing": len(standing), "unacknowledged": len(waiting)}


def station(request: Request) -> Station:
    """The station of the application serving ``request`` (a FastAPI dependency)."""
    value: Station = request.app.state.station
    return value
