"""Sessions, CSRF tokens and the login rate limit of the operator station.

A login opens a server-side session named by a random token in an ``HttpOnly``,
``SameSite=Strict`` cookie; it ends at logout or after ``lifetime`` seconds without use.
Every state-changing request carries the session's CSRF token (a form field or the
``X-CSRF-Token`` header); the login form, before any session, carries a token that must
match a cookie of its own (double submit). Failed logins are counted per user name and
per client; past ``attempts`` in ``window`` seconds the login answers 429.
"""

from __future__ import annotations

import secrets
import threading
import time as clock
from collections import deque
from dataclasses import dataclass, field

from fastapi import HTTPException, Request

from dpfdi.hmi.users import User

__all__ = ["HEADERS", "LoginLimiter", "Session", "Sessions", "check_csrf"]

#: Sent with every answer: only the station's own scripts, styles and images, never framed
#: by another site, and no page kept in a shared cache.
HEADERS = {
    "Content-Security-Policy": "default-src 'self'; frame-ancestors 'none'; form-action 'self'",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
    "Cache-Control": "no-store",
}

#: Cookie holding the session token.
SESSION_COOKIE = "dpfdi_session"

#: Cookie holding the login form's CSRF token.
LOGIN_COOKIE = "dpfdi_login"


@dataclass
class Session:
    """A logged-in user's session."""

    token: str
    user: User
    csrf: str
    last_used: float = field(default_factory=clock.monotonic)


class Sessions:
    """Server-side sessions; expired ones are refused with 401."""

    def __init__(self, lifetime: float) -> None:
        self.lifetime = lifetime
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()

    def open(self, user: User) -> Session:
        """A new session for ``user``."""
        session = Session(secrets.token_urlsafe(32), user, secrets.token_urlsafe(32))
        with self._lock:
            self._sessions[session.token] = session
        return session

    def close(self, token: str | None) -> None:
        """End a session (nothing if there is none)."""
        with self._lock:
            self._sessions.pop(token or "", None)

    def lookup(self, request: Request) -> tuple[Session | None, bool]:
        """The request's live session, and whether it carried an expired one."""
        token = request.cookies.get(SESSION_COOKIE)
        if not token:
            return None, False
        now = clock.monotonic()
        with self._lock:
            session = self._sessions.get(token)
            if session is None:
                return None, True
            if now - session.last_used > self.lifetime:
                del self._sessions[token]
                return None, True
            session.last_used = now
        return session, False


def check_csrf(request: Request, expected: str, submitted: str | None) -> None:
    """Refuse (403) a state-changing request whose CSRF token is missing or wrong."""
    token = submitted or request.headers.get("x-csrf-token")
    if not token or not secrets.compare_digest(token, expected):
        raise HTTPException(403, "missing or wrong CSRF token: reload the page and try again")


class LoginLimiter:
    """At most ``attempts`` failed logins per user name and per client in ``window`` s."""

    def __init__(self, attempts: int = 5, window: float = 60.0) -> None:
        self.attempts = attempts
        self.window = window
        self._failures: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, key: str, now: float) -> deque[float]:
        times = self._failures.setdefault(key, deque())
        while times and now - times[0] > self.window:
            times.popleft()
        return times

    def check(self, *keys: str) -> None:
        """Refuse (429) a login while any of ``keys`` has too many recent failures."""
        now = clock.monotonic()
        with self._lock:
            for key in keys:
                times = self._recent(key, now)
                if len(times) >= self.attempts:
                    wait = self.window - (now - times[0])
                    raise HTTPException(429, f"too many failed logins: try again in "
                                             f"{max(wait, 1.0):.0f} s")

    def failed(self, *keys: str) -> None:
        """Count a failed login for every key."""
        now = clock.monotonic()
        with self._lock:
            for key in keys:
                self._recent(key, now).append(now)
