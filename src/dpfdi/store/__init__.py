"""The permanent record of a vessel: an embedded SQLite store."""

from __future__ import annotations

from dpfdi.store.sqlite import (
    SCHEMA_VERSION,
    CommentRecord,
    EventRecord,
    SignalSample,
    Store,
    StoreError,
    VerdictRecord,
)

__all__ = [
    "SCHEMA_VERSION", "CommentRecord", "EventRecord", "SignalSample", "Store", "StoreError",
    "VerdictRecord",
]
