"""Server-sent events: a ``change`` message whenever the store changed (checked 4 times a s)."""

from __future__ import annotations

import asyncio
import sqlite3
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Depends, Request
from fastapi.responses import StreamingResponse

from dpfdi.hmi.context import Station, station

router = APIRouter()

#: How often the store is checked for a change [s]; pages refresh within this plus a render.
POLL_PERIOD = 0.25

#: A comment line this often keeps proxies from closing an idle stream [s].
HEARTBEAT = 15.0


async def _changes(request: Request, hmi: Station) -> AsyncIterator[str]:
    connection = sqlite3.connect(f"file:{hmi.db}?mode=ro", uri=True, timeout=1.0)
    try:
        last = connection.execute("PRAGMA data_version").fetchone()[0]
        idle = 0.0
        yield "retry: 1000\n\n"
        while not await request.is_disconnected():
            await asyncio.sleep(POLL_PERIOD)
            version = connection.execute("PRAGMA data_version").fetchone()[0]
            idle += POLL_PERIOD
            if version != last:
                last, idle = version, 0.0
                yield f"event: change\ndata: {version}\n\n"
            elif idle >= HEARTBEAT:
                idle = 0.0
                yield ": still here\n\n"
    finally:
        connection.close()


@router.get("/live")
async def live(request: Request, hmi: Annotated[Station, Depends(station)]) -> StreamingResponse:
    """The stream of store changes the pages listen to."""
    return StreamingResponse(_changes(request, hmi), media_type="text/event-stream",
                             headers={"Cache-Control": "no-store"})
