"""Arrays in checkpoints: float64 bytes in base64, NaN kept, no number printed.

A checkpoint is written every few seconds; as JSON numbers, the supervisor's
minutes of history and the streams' memories cost milliseconds to print and
parse each time. Their exact bytes, base64-encoded, cost microseconds and
restore the same floats (NaN included).
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["pack", "unpack"]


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
