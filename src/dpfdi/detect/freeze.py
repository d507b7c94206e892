"""Freeze test: a stuck sensor repeats its reading while a live one keeps moving.

A live instrument with noise ``sigma`` and quantisation step ``q`` repeats its
previous reading with probability ``p`` (about ``q/(2·sigma·sqrt(pi))`` when
``q << sigma``, zero without quantisation). The expected wait for ``N`` repeats
in a row is ``(1 - p^N)/((1 - p)·p^N)``, so the run length needed for a target
ARL0 follows in closed form.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dpfdi.checks import count, non_negative
from dpfdi.detect.base import SequentialTest
from dpfdi.errors import ParameterError

__all__ = ["MINIMUM_REPEATS", "FreezeTest", "freeze_repeats", "repeat_probability"]

FloatArray = NDArray[np.float64]

#: Fewest repeats ever required (0.5 s at 10 Hz).
MINIMUM_REPEATS = 5


def repeat_probability(noise: float, quantum: float) -> float:
    """Probability that a live reading equals the previous one.

    >>> repeat_probability(1.0, 0.0)
    0.0
    >>> round(repeat_probability(1.0, 0.1), 4)
    0.0282
    """
    if quantum <= 0.0:
        return 0.0
    if noise <= 0.0:
        return 1.0
    # Difference of two readings ~ N(0, 2·sigma²); equal when it rounds to zero.
    spread = math.sqrt(2.0) * noise
    return float(math.erf(quantum / 2.0 / (spread * math.sqrt(2.0))))


#: A repeat probability this close to 1 means every reading repeats: no freeze test.
_CERTAIN = 1.0 - 1e-12


def freeze_repeats(run_length: float, probability: float) -> int:
    """Consecutive repeats the freeze test waits for: the one rule of batch and stream.

    ``probability`` is how often a live reading equals the previous one; a run of
    ``r`` repeats then starts with probability ``p^r`` per sample, so ``r`` is the
    least with ``p^-r`` above the target run length, plus one for margin, and at
    least :data:`MINIMUM_REPEATS`. A reading that always repeats (a quantum far
    above the noise) gives a count no stream reaches: such a sensor is never called
    stuck.

    >>> freeze_repeats(1e9, 0.0), freeze_repeats(1e9, 0.5), freeze_repeats(1e9, 1.0) > 1e12
    (5, 31, True)
    """
    p = min(max(float(probability), 0.0), _CERTAIN)
    if p <= 0.0:
        return MINIMUM_REPEATS
    return max(MINIMUM_REPEATS, math.ceil(math.log(run_length) / -math.log(p)) + 1)


class FreezeTest(SequentialTest):
    """Alarm after ``repeats`` consecutive readings identical to within ``resolution``.

    >>> test = FreezeTest(repeats=5)
    >>> [test.update(v) for v in (1.0, 1.1, 1.1, 1.1, 1.1, 1.1, 1.1)][-2:]
    [False, True]
    """

    name = "freeze"

    def __init__(self, repeats: int, resolution: float = 0.0) -> None:
        self.repeats = count("FreezeTest", "repeats", repeats, 2)
        self.resolution = non_negative("FreezeTest", "resolution", resolution)
        self._previous: float | None = None
        self._count = 0

    @classmethod
    def for_run_length(cls, run_length: float, noise: float, quantum: float = 0.0) -> FreezeTest:
        """The test whose false-alarm average run length is at least ``run_length``."""
        p = repeat_probability(noise, quantum)
        if p >= 1.0:
            raise ParameterError(
                "a sensor whose noise is below its quantisation step cannot be tested for freezing"
            )
        return cls(freeze_repeats(run_length, p), resolution=quantum / 2.0 if quantum > 0 else 0.0)

    @property
    def threshold(self) -> float:
        return float(self.repeats)

    @property
    def statistic(self) -> float:
        return float(self._count)

    def update(self, value: float) -> bool:
        if self._previous is not None and abs(value - self._previous) <= self.resolution:
            self._count += 1
        else:
            self._count = 0
        self._previous = value
        return self._count >= self.repeats

    def reset(self) -> None:
        self._previous = None
        self._count = 0

    def get_state(self) -> dict[str, object]:
        return {"previous": self._previous, "count": self._count}

    def set_state(self, state: dict[str, object]) -> None:
        previous = state["previous"]
        self._previous = None if previous is None else float(previous)  # type: ignore[arg-type]
        self._count = int(state["count"])  # type: ignore[call-overload]

    def run(self, values: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=float)
        if not len(x):
            return np.zeros(0)
        previous = np.concatenate([[np.nan if self._previous is None else self._previous], x[:-1]])
        same = np.abs(x - previous) <= self.resolution
        # Length of the current run of repeats, vectorised.
        index = np.arange(len(x))
        last_break = np.maximum.accumulate(np.where(~same, index, -1))
        counts = np.where(same, index - last_break, 0).astype(float)
        leading = len(x) if same.all() else int(np.argmin(same))
        counts[:leading] += self._count
        self._previous = float(x[-1])
        self._count = int(counts[-1])
        return counts
