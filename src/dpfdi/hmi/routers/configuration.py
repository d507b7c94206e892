"""The loaded configuration and its isolability report, read-only."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request
from fastapi.responses import HTMLResponse

from dpfdi.hmi.context import Station, station
from dpfdi.rules.isolability import isolability

router = APIRouter()


@router.get("/configuration", response_class=HTMLResponse)
def configuration_page(
    request: Request, hmi: Annotated[Station, Depends(station)]
) -> HTMLResponse:
    """The configuration's text, its instruments and which faults it can isolate."""
    report = isolability(hmi.system)
    return hmi.render(request, "configuration", config=hmi.config, text=hmi.config_text,
                      report=report, system=hmi.system)
