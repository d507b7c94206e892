"""The small interface every sequential test shares.

A test consumes one normalised sample at a time with :meth:`SequentialTest.update`
and reports whether it alarms; :meth:`run` processes a whole series at once and
returns the statistic at every sample. Thresholds follow from a target average
run length under no fault (ARL0, in samples of the series the test sees).
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

__all__ = ["SequentialTest", "first_alarm"]

FloatArray = NDArray[np.float64]


class SequentialTest(ABC):
    """A test that watches a stream of samples and alarms on a change."""

    #: Short name used in reports, e.g. ``"mean"``.
    name: str = ""

    @property
    @abstractmethod
    def threshold(self) -> float:
        """The alarm threshold of the statistic."""

    @property
    @abstractmethod
    def statistic(self) -> float:
        """The current value of the statistic."""

    @abstractmethod
    def update(self, value: float) -> bool:
        """Consume one sample; true when the statistic reaches the threshold."""

    @abstractmethod
    def reset(self) -> None:
        """Forget the past (after an alarm has been handled)."""

    @abstractmethod
    def get_state(self) -> dict[str, object]:
        """The test's memory, JSON-ready, for resuming after a restart."""

    @abstractmethod
    def set_state(self, state: dict[str, object]) -> None:
        """Restore the memory written by :meth:`get_state`."""

    def copy(self) -> SequentialTest:
        """A test with its own copy of this one's memory (a planned span runs on it)."""
        twin = copy.copy(self)
        twin.set_state(self.get_state())
        return twin

    def run(self, values: FloatArray) -> FloatArray:
        """Statistic after each sample of ``values``, from the current state, without reset.

        Subclasses may override with a vectorised version giving the same numbers.
        """
        out = np.empty(len(values))
        for index, value in enumerate(np.asarray(values, dtype=float)):
            self.update(float(value))
            out[index] = self.statistic
        return out


def first_alarm(statistic: FloatArray, threshold: float) -> int | None:
    """Index of the first sample whose statistic reaches ``threshold``, or ``None``.

    >>> first_alarm(np.array([0.0, 1.0, 3.0, 5.0]), 2.5)
    2
    """
    above = np.flatnonzero(np.asarray(statistic) >= threshold)
    return int(above[0]) if above.size else None
