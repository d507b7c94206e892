"""The overview: one tile per thruster."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request
from fastapi.responses import HTMLResponse

from dpfdi.hmi.context import Station, station
from dpfdi.hmi.views import overview

router = APIRouter()


@router.get("/", response_class=HTMLResponse)
def overview_page(request: Request, hmi: Annotated[Station, Depends(station)]) -> HTMLResponse:
    """Scheduler state, rule matrix, instruments and isolated fault of each thruster."""
    with hmi.store() as store:
        tiles = overview(store, hmi.system, hmi.units)
    return hmi.render(request, "overview", live=True, tiles=tiles)
