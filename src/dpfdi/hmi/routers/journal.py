"""The journal: the events, searchable, and their CSV export."""

from __future__ import annotations

import csv
import io
import json
from typing import Annotated

from fastapi import APIRouter, Depends, Request
from fastapi.responses import HTMLResponse, Response

from dpfdi.hmi.context import Station, station
from dpfdi.hmi.views import journal, sources
from dpfdi.supervisor.events import KINDS

router = APIRouter()

#: Events shown on one page (the CSV export has them all).
PAGE_SIZE = 500


def _blank(text: str | None) -> str | None:
    return text.strip() or None if text is not None else None


def _search(hmi: Station, since: float | None, until: float | None, source: str | None,
            sensor: str | None, kind: str | None, text: str | None,
            limit: int | None) -> tuple[list, list[str]]:
    with hmi.store() as store:
        events = journal(store, since=since, until=until, source=_blank(source),
                         sensor=_blank(sensor), kind=_blank(kind), text=_blank(text),
                         limit=limit)
        names = sources(store)
    return events, names


@router.get("/journal", response_class=HTMLResponse)
def journal_page(
    request: Request, hmi: Annotated[Station, Depends(station)],
    since: float | None = None, until: float | None = None, source: str | None = None,
    sensor: str | None = None, kind: str | None = None, text: str | None = None,
) -> HTMLResponse:
    """The last events matching the search, oldest first."""
    events, names = _search(hmi, since, until, source, sensor, kind, text, PAGE_SIZE)
    query = request.url.query
    return hmi.render(request, "journal", live=True, header="parts/journal_form.html",
                      events=events, sources=names, query=query,
                      search={"since": since, "until": until, "source": source or "",
                              "sensor": sensor or "", "kind": kind or "", "text": text or ""},
                      kinds=list(KINDS))


@router.get("/journal.csv")
def journal_csv(
    hmi: Annotated[Station, Depends(station)],
    since: float | None = None, until: float | None = None, source: str | None = None,
    sensor: str | None = None, kind: str | None = None, text: str | None = None,
) -> Response:
    """Every event matching the search, as CSV."""
    events, _ = _search(hmi, since, until, source, sensor, kind, text, None)
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["id", "time", "wall_time", "kind", "source", "sensor", "message", "data"])
    for e in events:
        writer.writerow([e.id, f"{e.time:.10g}", e.wall_time or "", e.kind, e.source,
                         e.sensor or "", e.message, json.dumps(e.data, sort_keys=True)])
    return Response(buffer.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition": 'attachment; filename="journal.csv"'})
