"""The one state protocol: every object with a memory checkpoints and resumes through it.

``get_state()`` gives a JSON-ready dictionary; ``set_state(state)`` brings an object
built with the same parameters to it, so that it continues exactly as the one that
never stopped (a restart after ``kill -9``). The sequential tests, the residual
streams, the monitor, the on-line identification, the tracker, the alarm list, the
supervisor and the fleet all follow it (tests/test_state_protocol.py).

Arrays in a state are :func:`pack`-ed: float64 bytes in base64, NaN kept, no number
printed. A checkpoint is written every few seconds; as JSON numbers, the supervisor's
minutes of history and the streams' memories cost milliseconds to print and parse each
time. Their exact bytes, base64-encoded, cost microseconds and restore the same floats.
"""

from __future__ import annotations

import base64
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Stateful", "pack", "unpack"]


@runtime_checkable
class Stateful(Protocol):
    """An object whose memory is saved and restored as JSON-ready data."""

    def get_state(self) -> dict[str, Any]:
        """The object's memory, JSON-ready."""
        ...

    def set_state(self, state: dict[str, Any]) -> None:
        """Resume from :meth:`get_state`'s output."""
        ...


def pack(values: ArrayLike) -> dict[str, Any]:
    """JSON-ready exact form of a float array.

    >>> unpack(pack([[1.0, float("nan")], [0.1, -2.5]])).tolist()[1]
    [0.1, -2.5]
    """
    array = np.ascontiguousarray(values, dtype="<f8")
    return {"shape": list(array.shape),
            "float64": base64.b64encode(array.tobytes()).decode("ascii")}


def unpack(packed: dict[str, Any]) -> NDArray[np.float64]:
    """The array :func:`pack` stored."""
    data = np.frombuffer(base64.b64decode(packed["float64"]), dtype="<f8")
    return data.reshape(packed["shape"]).astype(float)
