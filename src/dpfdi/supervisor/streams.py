"""One residual watched on line: block means, AR prewhitening, the three sequential tests.

Fed sample by sample (or in frames), :class:`ResidualStream` gives exactly the
numbers the batch :func:`dpfdi.rules.sequential.test_residual` gives on the whole
record, and latches its first alarm. Its memory is JSON-ready for checkpoints.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.cusum import MeanCusum
from dpfdi.detect.decorrelate import Whitener
from dpfdi.detect.glr import DriftGlr
from dpfdi.detect.variance import VarianceCusum

__all__ = ["ResidualAlarm", "ResidualStream"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ResidualAlarm:
    """The first alarm of a residual: when, which test, and when the change began."""

    index: int
    test: str
    change_index: int


class ResidualStream:
    """Sequential tests of one normalised residual, on line.

    ``index`` counts the samples of the residual since the stream started; blocks
    are aligned on it, as in the batch tests.
    """

    def __init__(self, whitener: Whitener, run_length: float) -> None:
        self.whitener = whitener
        self.tests = {
            "mean": MeanCusum.for_run_length(whitener.run_length(run_length, "mean")),
            "variance": VarianceCusum.for_run_length(whitener.run_length(run_length, "variance")),
            "drift": DriftGlr.for_run_length(whitener.run_length(run_length, "drift")),
        }
        self.index = 0
        self._sum = 0.0
        self._valid = True
        self._history: deque[float] = deque(maxlen=max(len(whitener.coefficients), 1))
        self._since_zero = {"mean": 0, "variance": 0}
        self.alarm: ResidualAlarm | None = None
        self.ratios = {name: 0.0 for name in self.tests}

    def push(self, values: FloatArray, valid: NDArray[np.bool_]) -> ResidualAlarm | None:
        """Consume samples; return the alarm if it happens in them (it latches)."""
        raised = None
        for value, ok in zip(np.asarray(values, dtype=float), valid, strict=True):
            self._sum += float(value) if ok else 0.0
            self._valid &= bool(ok) and math.isfinite(float(value))
            self.index += 1
            if self.index % self.whitener.block:
                continue
            mean = self._sum / self.whitener.block if self._valid else math.nan
            self._sum, self._valid = 0.0, True
            alarm = self._block(mean)
            if alarm is not None and raised is None:
                raised = alarm
        return raised

    def _block(self, mean: float) -> ResidualAlarm | None:
        coefficients = self.whitener.coefficients
        lags = list(self._history)[::-1]
        if math.isfinite(mean) and len(lags) >= len(coefficients) and all(
            math.isfinite(x) for x in lags[: len(coefficients)]
        ):
            innovation = (mean - sum(c * x for c, x in zip(coefficients, lags, strict=False)))
            innovation /= self.whitener.innovation
        else:
            innovation = math.nan
        if coefficients:
            self._history.append(mean)
        if not math.isfinite(innovation):
            # As in the batch tests: an unusable block enters as 0 and cannot alarm.
            for name, test in self.tests.items():
                test.update(0.0)
                self.ratios[name] = 0.0
            self._since_zero = {name: 0 for name in self._since_zero}
            return None
        end = self.index - 1
        raised = None
        for name, test in self.tests.items():
            alarmed = test.update(innovation)
            self.ratios[name] = test.statistic / test.threshold
            if name in self._since_zero:
                self._since_zero[name] = 0 if test.statistic <= 0 else self._since_zero[name] + 1
            if alarmed and self.alarm is None and raised is None:
                raised = ResidualAlarm(end, name, self._change_index(name, end))
        if raised is not None:
            self.alarm = raised
        return raised

    def _change_index(self, name: str, end: int) -> int:
        block = self.whitener.block
        if name == "drift":
            length = self.tests["drift"].length  # type: ignore[attr-defined]
        else:
            length = self._since_zero[name]
        return max(end - length * block + 1, 0)

    def reset(self) -> None:
        """Forget the alarm and the tests' memory (after a repair)."""
        for test in self.tests.values():
            test.reset()
        self.alarm = None
        self._since_zero = {"mean": 0, "variance": 0}

    def get_state(self) -> dict[str, Any]:
        """JSON-ready memory."""
        return {
            "index": self.index, "sum": self._sum, "valid": self._valid,
            "history": [x if math.isfinite(x) else None for x in self._history],
            "since_zero": dict(self._since_zero),
            "alarm": None if self.alarm is None else vars(self.alarm).copy(),
            "tests": {name: test.get_state() for name, test in self.tests.items()},
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output."""
        self.index = int(state["index"])
        self._sum = float(state["sum"])
        self._valid = bool(state["valid"])
        self._history.clear()
        self._history.extend(math.nan if x is None else float(x) for x in state["history"])
        self._since_zero = {k: int(v) for k, v in state["since_zero"].items()}
        alarm = state["alarm"]
        self.alarm = None if alarm is None else ResidualAlarm(**alarm)
        for name, test_state in state["tests"].items():
            self.tests[name].set_state(test_state)
