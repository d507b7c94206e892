"""The operator station's application: routers, static files, error pages wired together."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from importlib.resources import files
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException

from dpfdi.application.commands import expire_idle_shelves
from dpfdi.hmi.context import Station
from dpfdi.hmi.routers import alarms, auth, configuration, journal, live, overview, trends
from dpfdi.hmi.security import HEADERS

__all__ = ["create_app"]

#: How often shelves made while no supervisor runs are checked for their end [s].
SHELF_CHECK = 0.5


def create_app(hmi: Station) -> FastAPI:
    """The FastAPI application of the operator station ``hmi``."""

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        task = asyncio.create_task(_expire_idle_shelves(hmi))
        yield
        task.cancel()

    app = FastAPI(title="dpfdi operator station", lifespan=lifespan, docs_url=None,
                  redoc_url=None, openapi_url=None)
    app.state.station = hmi
    app.mount("/static", StaticFiles(directory=str(files("dpfdi.hmi") / "static")),
              name="static")
    for module in (overview, alarms, trends, journal, configuration, auth, live):
        app.include_router(module.router)
    app.middleware("http")(_secure_headers)
    app.add_exception_handler(HTTPException, _error)  # type: ignore[arg-type]
    app.add_exception_handler(RequestValidationError, _invalid)  # type: ignore[arg-type]
    return app


async def _secure_headers(request: Request, call_next: Any) -> Response:
    response: Response = await call_next(request)
    for name, value in HEADERS.items():
        if name != "Cache-Control" or not request.url.path.startswith("/static/"):
            response.headers.setdefault(name, value)
    return response


async def _expire_idle_shelves(hmi: Station) -> None:
    while True:
        await asyncio.sleep(SHELF_CHECK)
        with contextlib.suppress(Exception):
            await asyncio.to_thread(_expire_once, hmi)


def _expire_once(hmi: Station) -> None:
    with hmi.store() as store:
        if not hmi.live(store):
            expire_idle_shelves(store)


def _wants_page(request: Request) -> bool:
    return (not request.url.path.startswith("/api/")
            and "text/html" in request.headers.get("accept", ""))


async def _error(request: Request, error: HTTPException) -> Response:
    """A refusal: an error page for a browser, JSON ``{"detail": …}`` for the API."""
    if _wants_page(request):
        hmi: Station = request.app.state.station
        return hmi.render(request, "error", status_code=error.status_code,
                          status=error.status_code, detail=error.detail)
    return JSONResponse({"detail": error.detail}, status_code=error.status_code)


async def _invalid(request: Request, error: RequestValidationError) -> Response:
    problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in error.errors())
    return await _error(request, HTTPException(400, problems))
