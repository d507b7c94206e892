"""Thresholds of the sequential tests from target false-alarm run lengths.

The look-up of the table that :mod:`dpfdi.detect.calibration` measures offline
(``calibration.json``, shipped with the package): the tests read their thresholds
here, and the offline calibration, which builds and runs the tests, writes them.
Beyond the tabulated Brook–Evans curves the parallel CUSUM's threshold follows
Siegmund's asymptote.
"""

from __future__ import annotations

import json
import math
from functools import cache
from importlib import resources
from typing import Any

import numpy as np

from dpfdi.errors import ParameterError

__all__ = ["SIEGMUND_OVERSHOOT", "extrapolated_threshold", "siegmund_log_run_length",
           "tabulated_curve", "threshold_for"]


#: Siegmund's correction of the CUSUM threshold for the overshoot of a Gaussian walk.
SIEGMUND_OVERSHOOT = 1.166

#: Part of a Brook–Evans curve, as ``log ARL0``, where its quadrature is accurate.
_RELIABLE_LOG_RUN_LENGTH = (5.0, 25.0)


def siegmund_log_run_length(threshold: float, reference: float) -> float:
    """Siegmund's ``log ARL0`` of a one-sided CUSUM on white N(0, 1) values.

    ``ARL0 ≈ (e^b − 1 − b) / (2k²)`` with ``b = 2k·(h + 1.166)``; exact in the limit of a
    large threshold up to a constant, which :func:`extrapolated_threshold` measures.

    >>> round(siegmund_log_run_length(4.0, 0.5), 2)  # Brook–Evans: log 335 = 5.81
    5.82
    """
    b = 2.0 * reference * (threshold + SIEGMUND_OVERSHOOT)
    return float(b + math.log(-math.expm1(-b) - b * math.exp(-b)) - math.log(2 * reference**2))


def extrapolated_threshold(
    log_run_length: float, reference: float, thresholds: np.ndarray, logs: np.ndarray
) -> float:
    """Threshold for a ``log ARL0`` beyond a Brook–Evans curve ``(thresholds, logs)``.

    Siegmund's formula, shifted by its median offset from the curve where the curve is
    accurate: beyond ARL0 ≈ e^30 the quadrature loses precision, while the formula's
    slope ``2k`` is the exact asymptote. The result never falls below the curve's last
    threshold continued at that slope, so the threshold grows with the target.

    >>> from dpfdi.detect.cusum import run_length_curve
    >>> h, logs = run_length_curve(1.0)
    >>> far = extrapolated_threshold(50.0, 1.0, h, logs)
    >>> round(far, 1), round(extrapolated_threshold(60.0, 1.0, h, logs) - far, 3)
    (24.2, 5.0)
    """
    low, high = _RELIABLE_LOG_RUN_LENGTH
    reliable = (logs >= low) & (logs <= high)
    points = zip(thresholds[reliable], logs[reliable], strict=True)
    offsets = [log - siegmund_log_run_length(float(h), reference) for h, log in points]
    offset = float(np.median(offsets)) if offsets else 0.0
    slope = 2.0 * reference
    b = log_run_length - offset + math.log(2 * reference**2)
    for _ in range(50):
        b = log_run_length - offset + math.log(2 * reference**2) - math.log(
            -math.expm1(-b) - b * math.exp(-b))
    asymptote = b / slope - SIEGMUND_OVERSHOOT
    continued = float(thresholds[-1]) + (log_run_length - float(logs[-1])) / slope
    return max(asymptote, continued)


@cache
def _table() -> dict[str, Any]:
    text = resources.files("dpfdi.detect").joinpath("calibration.json").read_text("utf-8")
    data: dict[str, Any] = json.loads(text)
    return data


def tabulated_curve(reference: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The shipped Brook–Evans curve ``(h, log ARL0)`` of a CUSUM reference, if tabulated."""
    curves = _table().get("curves", {})
    entry = curves.get(f"{reference:g}")
    if entry is None:
        return None
    return np.asarray(entry["h"], dtype=float), np.asarray(entry["log_arl"], dtype=float)


def threshold_for(test: str, run_length: float) -> float:
    """Threshold of ``test`` (``"mean"``, ``"variance"``, ``"drift"``) for a target ARL0.

    >>> round(threshold_for("mean", 1e4), 1) > round(threshold_for("mean", 1e3), 1)
    True
    """
    if run_length <= 1.0:
        raise ParameterError(f"threshold_for: run_length {run_length!r}: expected a target "
                             "above one sample")
    entry = _table()[test]
    return float((math.log(run_length) - entry["intercept"]) / entry["slope"])
