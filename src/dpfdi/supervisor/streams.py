"""One residual watched on line: block means, AR prewhitening, the three sequential tests.

Fed sample by sample (or in frames), :class:`ResidualStream` gives exactly the
numbers the batch :func:`dpfdi.rules.sequential.test_residual` gives on the whole
record, and latches its first alarm. Its memory is JSON-ready for checkpoints.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import NoiseWeights, covariance_root, covariance_rows, window_blocks
from dpfdi.detect.decorrelate import NOISE_ORDER, Whitener
from dpfdi.detect.last_block import filter_step, last_gradient_mean, last_row, predict_last
from dpfdi.filters import GaussianSmoother
from dpfdi.rules.sequential import residual_tests
from dpfdi.state import pack, unpack
from dpfdi.supervisor.prepared import Piece, PreparedBlocks, StreamMemory, prepare_blocks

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
        self.tests = residual_tests(whitener, run_length)
        self._thresholds = {name: test.threshold for name, test in self.tests.items()}
        #: The tests in order with their thresholds, as every block runs them, and whether
        #: the block count since the statistic was last zero is kept for it.
        self._plan = [(name, test, self._thresholds[name], name in ("mean", "variance"))
                      for name, test in self.tests.items()]
        self.index = 0
        self._block_size = whitener.block
        #: Stage 1 of white noise is a scale alone (the whitener is immutable).
        self._white_scale = math.sqrt(whitener.block) if whitener.noise == "white" else None
        self._sum = 0.0
        self._valid = True
        #: Stage 1 on kernels: the last samples' noise weights (normaliser, A, C, D; the
        #: parameter gradient, zeros for samples without one), and the last blocks' means
        #: and covariance rows; stage 2: the last stage-1 values.
        self._weights = np.zeros((4, 0))
        self._gradient: FloatArray | None = None
        self._size: int | None = None
        self._smoother: GaussianSmoother | None = None
        self._covariance: FloatArray | None = None
        self._means: deque[float] = deque(maxlen=NOISE_ORDER + 1)
        self._rows: deque[FloatArray] = deque(maxlen=NOISE_ORDER + 1)
        self._gradients: deque[FloatArray | None] = deque(maxlen=NOISE_ORDER + 1)
        #: The parameter filter's memory (information matrix and vector), None: the prior.
        self._information: FloatArray | None = None
        self._vector: FloatArray | None = None
        self._root: FloatArray | None = None
        self._history: deque[float] = deque(maxlen=max(len(whitener.coefficients), 1))
        self._since_zero = {"mean": 0, "variance": 0}
        self.alarm: ResidualAlarm | None = None
        self.ratios = {name: 0.0 for name in self.tests}
        #: The largest of ``ratios`` (asked for at every sample, changed at a block's end).
        self.peak = 0.0
        #: Announced pushes (:meth:`announce`) and the stage 1 prepared for their blocks.
        self._announced: Sequence[Piece] = ()
        self._announced_at = 0  # the next announced push
        self._prepared: PreparedBlocks | None = None

    def announce(self, pieces: Sequence[Piece]) -> None:
        """The next pushes, the very arrays (a replay read ahead): stage 1 of the blocks
        they complete is computed for all of them at the first
        (:mod:`~dpfdi.supervisor.prepared`); another push drops them."""
        self._announced, self._announced_at = pieces, 0
        self._prepared = None

    def prepare_announced(self) -> None:
        """Stage 1 of the announced pushes' blocks, if not yet computed (or computed when
        the stream had not yet the history it needs)."""
        if not self._prepared and self._announced_at < len(self._announced):
            self._prepared = prepare_blocks(self._memory(), self._remaining(
                self._announced_at))

    def consume_announced(self, count: int) -> None:
        """The first ``count`` announced pushes were taken at once (a planned span)."""
        self._announced_at = min(self._announced_at + count, len(self._announced))

    def _remaining(self, start: int) -> list[Piece]:
        """The announced pushes from the ``start``-th on (as one when they can be)."""
        joined = getattr(self._announced, "joined", None)
        if joined is not None:
            return [joined(start)]
        return list(self._announced[start:])

    def _take_announced(self, values: Any, valid: Any, weights: NoiseWeights | None) -> None:
        """Check a push against the announced one; prepare at the first."""
        at = self._announced_at
        expected = self._announced[at]
        self._announced_at = at + 1
        if values is not expected[0] or valid is not expected[1] or weights is not expected[2]:
            self._announced, self._announced_at = (), 0
            self._prepared = PreparedBlocks.none()
            return
        if self._prepared is None:
            self._prepared = prepare_blocks(self._memory(), self._remaining(at))

    def _memory(self) -> StreamMemory:
        return StreamMemory(
            self.whitener.block, self.index, self._sum, self._valid, self._weights,
            self._gradient, self._size, self._smoother, self._covariance, self._root,
            list(self._rows), list(self._means), list(self._gradients), self._information,
            self._vector)

    def push(
        self, values: FloatArray, valid: NDArray[np.bool_], weights: NoiseWeights | None = None
    ) -> ResidualAlarm | None:
        """Consume samples (with their noise ``weights`` when the whitener's stage 1 needs
        them); return the alarm if it happens in them (it latches)."""
        if self._announced_at < len(self._announced):
            self._take_announced(values, valid, weights)
        elif self._prepared:
            self._prepared = PreparedBlocks.none()
        values = np.asarray(values, dtype=float)
        valid = np.asarray(valid, dtype=bool)
        kernels = self.whitener.noise == "kernels"
        block = self.whitener.block
        raised = None
        position, count = 0, len(values)
        while position < count:
            # Up to the end of the current block: stage 1 sees the samples up to it alone.
            stop = min(count, position + block - self.index % block)
            piece, ok = values[position:stop], valid[position:stop]
            if kernels:
                self._remember(None if weights is None else weights.piece(position, stop),
                               stop - position)
            for value, good in zip(piece.tolist(), ok.tolist(), strict=True):
                self._sum += value if good else 0.0
                self._valid = self._valid and good and math.isfinite(value)
            self.index += stop - position
            position = stop
            if self.index % block == 0:
                alarm = self._end_block()
                if alarm is not None and raised is None:
                    raised = alarm
        return raised

    def push_one(self, value: float, valid: bool) -> ResidualAlarm | None:
        """Consume one sample of a residual whose stage 1 needs no noise weights."""
        self._sum += value if valid else 0.0
        self._valid = self._valid and valid and math.isfinite(value)
        self.index += 1
        if self.index % self._block_size:
            return None
        return self._end_block()

    def _end_block(self) -> ResidualAlarm | None:
        mean = self._sum / self.whitener.block if self._valid else math.nan
        self._sum, self._valid = 0.0, True
        return self._block(mean)

    def _remember(self, weights: NoiseWeights | None, count: int) -> None:
        """Keep the last samples' weights (zeros for samples pushed without)."""
        if weights is not None and not _same(weights.covariance, self._covariance):
            # A new model (tracked on line): what was learnt of its error no longer holds.
            self._covariance = weights.covariance
            self._information = self._vector = self._root = None
        if weights is not None and self._smoother is None:
            self._smoother = weights.smoother
            blocks = window_blocks(weights.smoother, self.whitener.block, NOISE_ORDER)
            self._size = blocks * self.whitener.block
        if weights is None:
            new = np.zeros((4, count))
        else:
            new = np.array([weights.normaliser, weights.smooth, weights.cross,
                            weights.derivative], dtype=float)
        known = self._weights.shape[1]
        self._weights = np.concatenate([self._weights, new], axis=1)
        gradient = None if weights is None else weights.gradient
        if gradient is not None or self._gradient is not None:
            width = (self._gradient.shape[1] if self._gradient is not None
                     else np.asarray(gradient).shape[1])
            if self._gradient is None:
                self._gradient = np.zeros((known, width))
            added = np.zeros((count, width)) if gradient is None else np.asarray(
                gradient, dtype=float)
            self._gradient = np.concatenate([self._gradient, added])
        if self._size is not None and self._weights.shape[1] > self._size:
            self._weights = self._weights[:, -self._size :]
            if self._gradient is not None:
                self._gradient = self._gradient[-self._size :]

    def _stage_one(self, mean: float) -> float:
        """Stage 1 of the block that just ended, as :meth:`Whitener.transform` computes it."""
        noise = self.whitener.noise
        if noise == "white":
            return mean * math.sqrt(self.whitener.block)
        if noise != "kernels":
            return mean
        prepared = self._prepared.pop(self.index) if self._prepared else None
        if prepared is not None and (prepared.mean == mean or (
                math.isnan(prepared.mean) and math.isnan(mean))):
            self._rows.append(prepared.row)
            self._means.append(mean)
            self._gradients.append(prepared.gradient)
            if self._root is None and self._covariance is not None:
                self._root = covariance_root(self._covariance)
            self._information, self._vector = prepared.information, prepared.vector
            return prepared.stage
        if prepared is not None:
            self._prepared = PreparedBlocks.none()  # not the block announced: block by block again
        if self._smoother is None:
            if math.isfinite(mean):
                raise ValueError("this residual's whitener needs its noise weights")
            # Blocks before any weights arrived hold no reading: no covariance either.
            self._rows.append(np.zeros(NOISE_ORDER + 1))
            self._means.append(mean)
            self._gradients.append(None)
            return math.nan
        block = self.whitener.block
        inside = self._weights.shape[1] // block * block
        recent = self._weights[:, :inside]
        if inside >= block + 2 * self._smoother.margin:
            row = last_row(recent, self._smoother, block, NOISE_ORDER)
        else:  # the record's first blocks: the rows of all of them
            normaliser, smooth, cross, derivative = recent
            row = covariance_rows(NoiseWeights(normaliser, smooth, cross, derivative,
                                               self._smoother), block, NOISE_ORDER)[-1]
        self._rows.append(row)
        self._means.append(mean)
        if self._covariance is None:
            self._gradients.append(None)
        elif self._gradient is None:
            self._gradients.append(np.zeros(len(self._covariance)))
        else:
            self._gradients.append(last_gradient_mean(self._weights[0], self._gradient, block))
        if len(self._rows) <= NOISE_ORDER:
            return math.nan
        extra = None
        if self._covariance is not None and all(g is not None for g in self._gradients):
            extra = np.array(self._gradients, dtype=float)
        stage, regressor = predict_last(np.array(self._rows), np.array(self._means),
                                        NOISE_ORDER, extra)
        if regressor is None or self._covariance is None:
            return stage
        if self._root is None:
            self._root = covariance_root(self._covariance)
        out, self._information, self._vector = filter_step(
            stage, regressor @ self._root, self._information, self._vector)
        return out

    def _block(self, mean: float) -> ResidualAlarm | None:
        scale = self._white_scale
        mean = mean * scale if scale is not None else self._stage_one(mean)
        coefficients = self.whitener.coefficients
        if not coefficients:  # stage 2 is a scale alone
            innovation = mean / self.whitener.innovation
        else:
            lags = list(self._history)[::-1]
            if math.isfinite(mean) and len(lags) >= len(coefficients) and all(
                math.isfinite(x) for x in lags[: len(coefficients)]
            ):
                innovation = mean - sum(c * x for c, x in zip(coefficients, lags, strict=False))
                innovation /= self.whitener.innovation
            else:
                innovation = math.nan
            self._history.append(mean)
        if not math.isfinite(innovation):
            # As in the batch tests: an unusable block enters as 0 and cannot alarm.
            for name, test in self.tests.items():
                test.update(0.0)
                self.ratios[name] = 0.0
            self.peak = 0.0
            self._since_zero = {name: 0 for name in self._since_zero}
            return None
        end = self.index - 1
        raised = None
        ratios, since_zero = self.ratios, self._since_zero
        for name, test, threshold, counted in self._plan:
            alarmed = test.update(innovation)
            statistic = test.statistic
            ratios[name] = statistic / threshold
            if counted:
                since_zero[name] = 0 if statistic <= 0 else since_zero[name] + 1
            if alarmed and self.alarm is None and raised is None:
                raised = ResidualAlarm(end, name, self._change_index(name, end))
        self.peak = max(ratios.values())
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
            "weights": pack(self._weights),
            "gradient": None if self._gradient is None else pack(self._gradient),
            "size": self._size,
            "means": [x if math.isfinite(x) else None for x in self._means],
            "rows": [row.tolist() for row in self._rows],
            "gradients": [None if g is None else g.tolist() for g in self._gradients],
            "covariance": None if self._covariance is None else np.asarray(
                self._covariance).tolist(),
            "information": None if self._information is None else self._information.tolist(),
            "vector": None if self._vector is None else self._vector.tolist(),
            "history": [x if math.isfinite(x) else None for x in self._history],
            "since_zero": dict(self._since_zero),
            "alarm": None if self.alarm is None else vars(self.alarm).copy(),
            "tests": {name: test.get_state() for name, test in self.tests.items()},
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output."""
        self._announced, self._announced_at = (), 0
        self._prepared = None
        self.index = int(state["index"])
        self._sum = float(state["sum"])
        self._weights = _array(state["weights"]).reshape(4, -1)
        gradient = state.get("gradient")
        self._gradient = None if gradient is None else _array(gradient)
        self._size = state.get("size")
        self._means.clear()
        self._means.extend(math.nan if x is None else float(x) for x in state.get("means", []))
        self._rows.clear()
        self._rows.extend(np.array(row, dtype=float) for row in state.get("rows", []))
        self._gradients.clear()
        self._gradients.extend(None if g is None else np.array(g, dtype=float)
                               for g in state.get("gradients", []))
        arrays = {key: None if state.get(key) is None else np.array(state[key], dtype=float)
                  for key in ("covariance", "information", "vector")}
        self._covariance = arrays["covariance"]
        self._root = None
        self._information, self._vector = arrays["information"], arrays["vector"]
        self._valid = bool(state["valid"])
        self._history.clear()
        self._history.extend(math.nan if x is None else float(x) for x in state["history"])
        self._since_zero = {k: int(v) for k, v in state["since_zero"].items()}
        alarm = state["alarm"]
        self.alarm = None if alarm is None else ResidualAlarm(**alarm)
        for name, test_state in state["tests"].items():
            self.tests[name].set_state(test_state)


def _array(saved: Any) -> FloatArray:
    """A saved array: packed, or as lists (checkpoints of version 1)."""
    return unpack(saved) if isinstance(saved, dict) else np.array(saved, dtype=float)


def _same(first: FloatArray | None, second: FloatArray | None) -> bool:
    if first is second:
        return True
    if first is None or second is None:
        return False
    return bool(np.array_equal(first, second))
