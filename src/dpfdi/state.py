"""The one state protocol: every object with a memory checkpoints and resumes through it.

``get_state()`` gives a JSON-ready dictionary; ``set_state(state)`` brings an object
built with the same parameters to it, so that it continues exactly as the one that
never stopped (a restart after ``kill -9``). The sequential tests, the residual
streams, the monitor, the on-line identification, the tracker, the alarm list, the
supervisor and the fleet all follow it (tests/test_state_protocol.py).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

__all__ = ["Stateful"]


@runtime_checkable
class Stateful(Protocol):
    """An object whose memory is saved and restored as JSON-ready data."""

    def get_state(self) -> dict[str, Any]:
        """The object's memory, JSON-ready."""
        ...

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state`'s output."""
        ...
