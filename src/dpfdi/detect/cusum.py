"""Two-sided CUSUM for a shift of the mean, with several reference values.

On a white, unit-variance residual, the CUSUM with reference ``k = delta/2`` is
the optimal detector of a mean shift ``delta`` (Lorden, Moustakides). The size
of a sensor fault is not known in advance, so dpfdi runs CUSUMs for several
design shifts in parallel, each side and each reference with the same share of
the false-alarm budget, and alarms when any of them does. Its delay stays close
to the optimum of a CUSUM that knows ``delta`` (``benchmarks/detection_delay.py``).

The average run length of one CUSUM follows from the Brook–Evans integral
equation (:func:`cusum_run_length`), which gives each component its threshold;
the union of the components is calibrated by simulation
(:mod:`dpfdi.detect.calibration`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.polynomial.legendre import leggauss
from numpy.typing import NDArray

from dpfdi.checks import above, positive
from dpfdi.detect.base import SequentialTest
from dpfdi.detect.quantiles import normal_cdf
from dpfdi.errors import ParameterError

__all__ = [
    "DESIGN_SHIFTS",
    "MeanCusum",
    "component_threshold",
    "cusum_run_length",
    "one_sided_cusum",
    "run_length_curve",
]

FloatArray = NDArray[np.float64]

#: Shifts (in units of the residual's standard deviation) the parallel CUSUMs are tuned for.
DESIGN_SHIFTS: tuple[float, ...] = (1.0, 2.0, 3.0, 5.0)


def cusum_run_length(
    threshold: float, reference: float, shift: float = 0.0, nodes: int = 96
) -> float:
    """Average run length of ``S = max(0, S + x - k)``, ``x ~ N(shift, 1)``, alarm at ``S >= h``.

    Solves the Brook–Evans (Page) integral equation
    ``L(z) = 1 + L(0)·Phi(k - z - mu) + ∫_0^h L(y)·phi(y + k - z - mu) dy``
    by Gauss–Legendre (Nyström) quadrature and returns ``L(0)``.

    >>> round(cusum_run_length(4.0, 0.5))  # tables give about 336
    335
    """
    x, weights = leggauss(nodes)
    y = (x + 1.0) * threshold / 2.0
    weights = weights * threshold / 2.0
    starts = np.concatenate([[0.0], y])
    difference = y[None, :] + reference - starts[:, None] - shift
    kernel = np.exp(-0.5 * difference**2) / np.sqrt(2.0 * np.pi) * weights[None, :]
    system = np.eye(nodes + 1)
    system[:, 0] -= normal_cdf(reference - starts - shift)
    system[:, 1:] -= kernel
    return float(np.linalg.solve(system, np.ones(nodes + 1))[0])


def one_sided_cusum(values: FloatArray, reference: float, start: float = 0.0) -> FloatArray:
    """Vectorised ``S_t = max(0, S_(t-1) + x_t - k)`` from ``S_0 = start``, without alarms.

    Uses the closed form of the Lindley recursion, ``S_t = X_t - min(min_(s<=t) X_s, -start)``
    with ``X`` the cumulative sum of ``x - k``.

    >>> one_sided_cusum(np.array([1.0, 1.0, -3.0, 2.0]), 0.5)
    array([0.5, 1. , 0. , 1.5])
    """
    walk = np.cumsum(np.asarray(values, dtype=float) - reference)
    floor = np.minimum(np.minimum.accumulate(walk), -start)
    return walk - floor


#: Largest ARL0 the threshold curve covers, as its logarithm (e^32 ≈ 8e13 samples).
_LARGEST_LOG_RUN_LENGTH = 32.0


@lru_cache(maxsize=16)
def _run_length_curve(reference: float) -> tuple[FloatArray, FloatArray]:
    """``(h, log ARL0)`` of a one-sided CUSUM: tabulated for the design references in
    ``calibration.json`` (``python -m dpfdi.detect.calibration curves``), else computed."""
    from dpfdi.detect.thresholds import tabulated_curve

    table = tabulated_curve(reference)
    if table is not None:
        return table
    return run_length_curve(reference)


def run_length_curve(reference: float) -> tuple[FloatArray, FloatArray]:
    """``(h, log ARL0)`` of a one-sided CUSUM on a grid of thresholds, up to ARL0 = e^32,
    from the Brook–Evans equation."""
    thresholds = [1e-6]
    logs = [math.log(cusum_run_length(1e-6, reference, nodes=48))]
    h = 0.05
    while logs[-1] < _LARGEST_LOG_RUN_LENGTH:
        value = cusum_run_length(h, reference, nodes=48)
        if not (math.isfinite(value) and value > math.exp(logs[-1])):
            break  # the quadrature has lost precision: stop the curve here
        thresholds.append(h)
        logs.append(math.log(value))
        h += 0.15 + 0.03 * h
    return np.asarray(thresholds), np.asarray(logs)


def component_threshold(run_length: float, reference: float) -> float:
    """Threshold ``h`` of a one-sided CUSUM with reference ``k`` whose ARL0 is ``run_length``.

    Interpolated on the Brook–Evans curve of ``log ARL0`` against ``h``, computed
    once per reference.

    >>> round(component_threshold(335.37, 0.5), 2)
    4.0
    """
    thresholds, logs = _run_length_curve(float(reference))
    target = math.log(run_length)
    if target <= logs[0]:
        return float(thresholds[0])  # even the lowest threshold alarms this rarely
    if target > logs[-1]:  # beyond the curve: Siegmund's asymptote
        from dpfdi.detect.thresholds import extrapolated_threshold

        return extrapolated_threshold(target, float(reference), thresholds, logs)
    return float(np.interp(target, logs, thresholds))


class MeanCusum(SequentialTest):
    """Parallel two-sided CUSUMs for a mean shift of a white unit-variance residual.

    Each one-sided component (reference ``k = shift/2``) gets its own threshold,
    chosen so that every component has the same average run length
    ``component_run_length`` (Brook–Evans): each design shift then has the same
    share of the false-alarm budget, and the union alarms when any component does.
    The statistic is the largest ``S_k/h_k``; the threshold is 1.

    Parameters
    ----------
    component_run_length : float
        ARL0 of each one-sided component (see :meth:`for_run_length` for the union's).
    shifts : sequence of float
        Design shifts, in standard deviations of the residual.

    Examples
    --------
    >>> test = MeanCusum(1e4)
    >>> [test.update(v) for v in (0.1, -0.2, 3.0, 3.0, 3.0)]
    [False, False, False, True, True]
    >>> test.direction
    1
    """

    name = "mean"

    def __init__(
        self, component_run_length: float, shifts: Sequence[float] = DESIGN_SHIFTS
    ) -> None:
        self.component_run_length = above("MeanCusum", "component_run_length",
                                          component_run_length, 1.0, infinite=True)
        if len(shifts) == 0:
            raise ParameterError("MeanCusum: shifts (): expected at least one design shift")
        for shift in shifts:
            positive("MeanCusum", "shift", shift)
        self.references = np.asarray(shifts, dtype=float) / 2.0
        self.limits = np.array(
            [component_threshold(self.component_run_length, float(k)) for k in self.references]
        )
        self._upper = [0.0] * len(self.references)
        self._lower = [0.0] * len(self.references)
        #: The components as floats: one update of four CUSUMs costs less without arrays.
        self._pairs = list(zip(self.references.tolist(), self.limits.tolist(), strict=True))
        self._last = 0.0

    @classmethod
    def for_run_length(
        cls, run_length: float, shifts: Sequence[float] = DESIGN_SHIFTS
    ) -> MeanCusum:
        """The test whose false-alarm average run length (of the union) is ``run_length``."""
        from dpfdi.detect.thresholds import threshold_for

        return cls(math.exp(threshold_for("mean", run_length)), shifts)

    @property
    def threshold(self) -> float:
        return 1.0

    @property
    def statistic(self) -> float:
        return self._last

    @property
    def direction(self) -> int:
        """+1 when the upper side leads, -1 when the lower side does."""
        upper = max(u / h for u, (_, h) in zip(self._upper, self._pairs, strict=True))
        lower = max(d / h for d, (_, h) in zip(self._lower, self._pairs, strict=True))
        return 1 if upper >= lower else -1

    def update(self, value: float) -> bool:
        value = float(value)
        upper, lower = self._upper, self._lower
        best = 0.0
        # Comparisons rather than max(): this runs once a block for every residual.
        for k, (reference, limit) in enumerate(self._pairs):
            up = upper[k] + value - reference
            down = lower[k] - value - reference
            up = up if up > 0.0 else 0.0
            down = down if down > 0.0 else 0.0
            upper[k], lower[k] = up, down
            ratio = (up if up > down else down) / limit
            if ratio > best:
                best = ratio
        self._last = best
        return best >= 1.0

    def _recount(self) -> None:
        self._last = max(max(u, d) / h for u, d, (_, h) in zip(
            self._upper, self._lower, self._pairs, strict=True))

    def reset(self) -> None:
        self._upper = [0.0] * len(self._pairs)
        self._lower = [0.0] * len(self._pairs)
        self._last = 0.0

    def get_state(self) -> dict[str, object]:
        return {"upper": list(self._upper), "lower": list(self._lower)}

    def set_state(self, state: dict[str, object]) -> None:
        self._upper = [float(v) for v in state["upper"]]  # type: ignore[attr-defined]
        self._lower = [float(v) for v in state["lower"]]  # type: ignore[attr-defined]
        self._recount()

    def run(self, values: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=float)
        best = np.zeros(len(x))
        for k, reference in enumerate(self.references):
            upper = one_sided_cusum(x, reference, float(self._upper[k]))
            lower = one_sided_cusum(-x, reference, float(self._lower[k]))
            best = np.maximum(best, np.maximum(upper, lower) / self.limits[k])
            if len(x):
                self._upper[k], self._lower[k] = float(upper[-1]), float(lower[-1])
        self._recount()
        return best
