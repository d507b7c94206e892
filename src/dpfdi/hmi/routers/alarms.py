"""The alarm list (ISA-18.2) and the operator's actions on it, as pages and as a JSON API.

Every action needs a logged-in user (403 without, 401 for an expired session), the
session's CSRF token (403 without) and, to shelve (for a time, or until the condition
clears) or take out of service, the engineer role; a shelf needs a reason, and lasts at most
:data:`~dpfdi.application.commands.LONGEST_SHELF`. An unknown alarm is 404, an action the
alarm's state does not allow 409, a bad field 400; in every refusal nothing is written.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response

from dpfdi.application.commands import ACTIONS, LONGEST_SHELF, record_action
from dpfdi.hmi.context import Station, alarm_summary, station
from dpfdi.hmi.security import Session
from dpfdi.hmi.views import ALARM_SORTS, alarm_rows, sources
from dpfdi.supervisor.alarms import AlarmError, AlarmState, Priority

router = APIRouter()

#: Shelf durations offered in the page [s] (any up to the longest shelf is accepted).
SHELF_CHOICES = ((10, "10 s"), (60, "1 min"), (600, "10 min"), (3600, "1 h"), (8 * 3600, "8 h"))

#: The actions that shelve an alarm, each of which needs a reason.
SHELVING = ("shelve", "shelve-until-clear")


def _perform(hmi: Station, session: Session, action: str, ids: list[int], comment: str,
             duration: float | None) -> list[Any]:
    """Check the request's fields and record the action; the transitions."""
    if action not in ACTIONS:
        raise HTTPException(400, f"unknown action {action!r}; expected one of "
                                 f"{', '.join(ACTIONS)}")
    if not ids:
        raise HTTPException(400, "select at least one alarm")
    needs_duration, _ = ACTIONS[action]
    if needs_duration and (duration is None or not math.isfinite(duration)
                           or not 0 < duration <= LONGEST_SHELF):
        raise HTTPException(400, f"a shelf lasts more than 0 and at most "
                                 f"{LONGEST_SHELF:g} s, got {duration!r}")
    if action in SHELVING and not comment.strip():
        raise HTTPException(400, "shelving needs a reason")
    with hmi.store() as store:
        try:
            return record_action(store, action, ids, session.user.name, comment=comment.strip(),
                                 duration=duration if needs_duration else None,
                                 role=session.user.role.value, live=hmi.live(store))
        except AlarmError as error:
            unknown = str(error).startswith("no alarm")
            raise HTTPException(404 if unknown else 409, str(error)) from None


@router.get("/alarms", response_class=HTMLResponse)
def alarms_page(
    request: Request, hmi: Annotated[Station, Depends(station)],
    sort: str = "priority", descending: bool = False, state: str | None = None,
    source: str | None = None, priority: str | None = None, sensor: str | None = None,
    normal: bool = False, done: str | None = None,
) -> HTMLResponse:
    """Annunciated alarms, the hidden ones, and (``normal``) those back to normal."""
    if sort not in ALARM_SORTS:
        raise HTTPException(400, f"sort by one of {', '.join(ALARM_SORTS)}, not {sort!r}")
    with hmi.store() as store:
        every = store.alarms()
        names = sources(store)
    active, hidden, back = alarm_rows(
        every, sort=sort, descending=descending, state=state or None, source=source or None,
        priority=priority or None, sensor=(sensor or "").strip() or None, show_normal=normal)
    return hmi.render(
        request, "alarms", active=active, hidden=hidden, back=back, sort=sort,
        descending=descending, filters={"state": state or "", "source": source or "",
                                        "priority": priority or "", "sensor": sensor or "",
                                        "normal": normal},
        states=[s.value for s in AlarmState], priorities=[p.value for p in Priority],
        sources=names, sorts=ALARM_SORTS, shelf_choices=SHELF_CHOICES, done=done,
        longest_shelf=LONGEST_SHELF,
        controls="parts/alarm_actions.html", header="parts/alarm_filters.html", live=True)


@router.get("/alarms/{alarm_id}", response_class=HTMLResponse)
def alarm_page(
    alarm_id: int, request: Request, hmi: Annotated[Station, Depends(station)],
) -> HTMLResponse:
    """One alarm, its operators' comments and its history: every change of state, why, by
    whom and when."""
    with hmi.store() as store:
        alarm = store.alarm(alarm_id)
        if alarm is None:
            raise HTTPException(404, f"no alarm {alarm_id}")
        history = store.transitions(alarm_id)
        comments = store.comments(alarm_id)
    return hmi.render(request, "alarm", live=True, alarm=alarm, history=history,
                      comments=comments, shelf_choices=SHELF_CHOICES,
                      longest_shelf=LONGEST_SHELF, controls="parts/alarm_actions.html")


@router.post("/alarms/actions")
async def alarms_form(request: Request, hmi: Annotated[Station, Depends(station)]) -> Response:
    """The alarm page's form: one action on the checked alarms."""
    form = await request.form()
    action = str(form.get("action", ""))
    engineer_only = ACTIONS.get(action, (False, False))[1]
    session = hmi.actor(request, _text(form.get("csrf_token")), engineer_only)
    try:
        ids = [int(str(value)) for value in form.getlist("alarm_id")]
    except ValueError:
        raise HTTPException(400, "alarm ids are whole numbers") from None
    duration = _number(form.get("duration"))
    transitions = _perform(hmi, session, action, ids, str(form.get("comment", "")), duration)
    done = f"{action}: {len(ids)} alarm(s), {len(transitions)} change(s) of state"
    return RedirectResponse(f"/alarms?done={done}", status_code=303)


@router.get("/api/alarms/summary")
def alarms_summary(hmi: Annotated[Station, Depends(station)]) -> JSONResponse:
    """The counts of the header's alarm summary."""
    with hmi.store() as store:
        return JSONResponse(alarm_summary(store))


@router.get("/api/alarms")
def alarms_json(hmi: Annotated[Station, Depends(station)]) -> JSONResponse:
    """Every alarm as JSON, by id."""
    with hmi.store() as store:
        return JSONResponse([a.to_dict() for a in store.alarms()])


@router.post("/api/alarms/{alarm_id}/{action}")
async def alarm_action(
    alarm_id: int, action: str, request: Request, hmi: Annotated[Station, Depends(station)],
) -> JSONResponse:
    """One action on one alarm: JSON ``{"comment": …, "duration": …}``, CSRF in the header
    ``X-CSRF-Token``; answers the alarm after the action."""
    try:
        body = await request.json() if await request.body() else {}
    except ValueError:
        raise HTTPException(400, "the body must be JSON") from None
    if not isinstance(body, dict):
        raise HTTPException(400, "the body must be a JSON object")
    engineer_only = ACTIONS.get(action, (False, False))[1]
    session = hmi.actor(request, None, engineer_only)
    duration = _number(body.get("duration"))
    transitions = _perform(hmi, session, action, [alarm_id], str(body.get("comment", "")),
                           duration)
    with hmi.store() as store:
        alarm = store.alarm(alarm_id)
    return JSONResponse({"alarm": alarm.to_dict() if alarm else None,
                         "transitions": [t.to_dict() for t in transitions]})


def _text(value: Any) -> str | None:
    return value if isinstance(value, str) else None


def _number(value: Any) -> float | None:
    if value is None or value == "":
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise HTTPException(400, f"a duration is a number of seconds, got {value!r}") from None
