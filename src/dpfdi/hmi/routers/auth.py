"""Login and logout; every attempt is recorded in the store."""

from __future__ import annotations

import secrets
from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from dpfdi.application.commands import store_time
from dpfdi.hmi.context import Station, station
from dpfdi.hmi.security import LOGIN_COOKIE, SESSION_COOKIE, check_csrf

router = APIRouter()

#: The source of the station's own events in the store.
STATION = "operator-station"


def _record(hmi: Station, message: str, **data: object) -> None:
    with hmi.store() as store:
        wall = datetime.now(UTC).isoformat(timespec="seconds")
        store.append_event(store_time(store), "access", STATION, message,
                           data={**data, "wall_time": wall})


def _safe_next(target: str | None) -> str:
    return target if target and target.startswith("/") and not target.startswith("//") else "/"


@router.get("/login", response_class=HTMLResponse)
def login_page(request: Request, hmi: Annotated[Station, Depends(station)],
               next: str | None = None) -> HTMLResponse:
    """The login form (with its own CSRF token in a cookie)."""
    token = secrets.token_urlsafe(32)
    response = hmi.render(request, "login", login_token=token, next=_safe_next(next),
                          users=len(hmi.users))
    response.set_cookie(LOGIN_COOKIE, token, httponly=True, samesite="strict")
    return response


@router.post("/login")
async def login(request: Request, hmi: Annotated[Station, Depends(station)]) -> Response:
    """Open a session; 400 without the login token, 401 for a wrong password, 429 when
    there were too many failures."""
    form = await request.form()
    expected = request.cookies.get(LOGIN_COOKIE)
    submitted = form.get("csrf_token")
    if not expected:
        raise HTTPException(403, "missing or wrong CSRF token: reload the login page")
    check_csrf(request, expected, submitted if isinstance(submitted, str) else None)
    name = str(form.get("username", "")).strip()
    client = request.client.host if request.client else "unknown"
    hmi.limiter.check(f"user:{name}", f"client:{client}")
    user = hmi.users.verify(name, str(form.get("password", "")))
    if user is None:
        hmi.limiter.failed(f"user:{name}", f"client:{client}")
        _record(hmi, f"failed login as {name!r} from {client}", user=name, client=client)
        raise HTTPException(401, "wrong user name or password")
    session = hmi.sessions.open(user)
    _record(hmi, f"{user.name} ({user.role.value}) logged in from {client}",
            operator=user.name, role=user.role.value, client=client)
    response = RedirectResponse(_safe_next(str(form.get("next", "/"))), status_code=303)
    response.set_cookie(SESSION_COOKIE, session.token, httponly=True, samesite="strict")
    response.delete_cookie(LOGIN_COOKIE)
    return response


@router.post("/logout")
async def logout(request: Request, hmi: Annotated[Station, Depends(station)]) -> Response:
    """End the session."""
    form = await request.form()
    session = hmi.session(request)
    if session is not None:
        submitted = form.get("csrf_token")
        check_csrf(request, session.csrf, submitted if isinstance(submitted, str) else None)
        hmi.sessions.close(session.token)
        _record(hmi, f"{session.user.name} logged out", operator=session.user.name)
    response = RedirectResponse("/", status_code=303)
    response.delete_cookie(SESSION_COOKIE)
    return response
