"""On-line evidence: every consistency test of the rule matrix, fed sample by sample.

The group functions use a centred filter, so a sample is evaluated once the
filter's half-length of later samples has arrived (``delay`` samples, 1.05 s at
10 Hz); the monitor evaluates them in frames and feeds each pair's residual to
its :class:`~dpfdi.supervisor.streams.ResidualStream`. Twin differences,
freeze tests and range checks run on the raw samples without delay. A NaN is
"no reading": every test whose window contains it skips that block.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np

from dpfdi.detect.freeze import FreezeTest, freeze_repeats
from dpfdi.detect.range import RangeCheck
from dpfdi.detect.settings import DetectionSettings
from dpfdi.identify.model import IdentifiedModel
from dpfdi.redundancy.residuals import twin_spread
from dpfdi.redundancy.system import System
from dpfdi.rules.decision import Decision
from dpfdi.rules.isolate import groups_disagree
from dpfdi.rules.sequential import RESIDUAL_TESTS
from dpfdi.rules.twin_sets import attributed_matrix, sets_with_disagreeing_twins, twin_sets
from dpfdi.supervisor.ahead import Ahead
from dpfdi.supervisor.events import Evidence
from dpfdi.supervisor.lookahead import FrameInputs, FramePieces, frame_inputs
from dpfdi.supervisor.set_blocks import TwinSetBlocks
from dpfdi.supervisor.streams import ResidualStream

__all__ = ["Evidence", "Monitor"]

#: Samples evaluated together by the group functions.
FRAME = 10


class Monitor:
    """All the tests of one system, on line."""

    def __init__(
        self,
        model: IdentifiedModel,
        system: System,
        settings: DetectionSettings,
        ranges: Mapping[str, tuple[float, float]] | None = None,
    ) -> None:
        self._model = model
        self.system = system
        self.devices = system.instruments
        self.delay = model.smoother.margin
        self.frame_size = FRAME
        pairs = list(combinations(range(len(system.groups)), 2))
        #: Twin sets attributed under an unmeasured load (None: every pair is tested).
        self.sets = twin_sets(system) if settings.unmeasured_load else None
        if self.sets is not None:
            pairs = [pair for pair in pairs if pair in self.sets]
        tests = len(pairs) * len(RESIDUAL_TESTS) + len(self.devices)
        run_length = settings.test_run_length(tests, model.sample_rate)
        names = [g.name for g in system.groups]
        self.pairs = {
            (i, j): ResidualStream(model.pair(names[i], names[j]).whitener, run_length)
            for i, j in pairs
        }
        self.twin_keys = sorted({tuple(sorted((d, system.twins[d]))) for d in self.devices
                                 if d in system.twins})
        self.twins = {
            f"{a}|{b}": ResidualStream(self._twin_whitener(a, b), run_length)
            for a, b in self.twin_keys
        }
        groups = system.groups
        #: Tests only a sensor fault fails: twins, and pairs of groups of one function.
        self._sensor_only = [s for (i, j), s in self.pairs.items()
                             if groups[i].function == groups[j].function]
        self._sensor_only += list(self.twins.values())
        self.freeze = {d: FreezeTest(self._repeats(d, run_length)) for d in self.devices}
        self.ranges = {d: RangeCheck(*span) for d, span in (ranges or {}).items()
                       if d in self.devices}
        #: Each instrument with its range check (None without one) and freeze test.
        self._device_tests = [(d, self.ranges.get(d), self.freeze[d]) for d in self.devices]
        self.frozen: dict[str, float] = {}
        self.out_of_range: dict[str, float] = {}
        self.first_pair_time: float | None = None
        self.device_since: dict[str, float] = {}
        self.count = 0
        self.processed = 0
        self._buffer: deque[tuple[float, tuple[float, ...]]] = deque(
            maxlen=FRAME + 2 * self.delay + 1
        )
        self._twins_for: Mapping[str, float] | None = None
        self._twin_steps: list[tuple[str, int, int, float, ResidualStream]] = []
        self._run_length = run_length
        self._paused: set[tuple[int, int]] = set()
        #: The twin sets' block means, first alarms and attributions.
        self.set_blocks = TwinSetBlocks(system, self.sets, model.sample_rate)
        #: The samples a replay announced, and the span planned over them.
        self.ahead = Ahead(self)
        self._labels: tuple[list[tuple[str, Any]], list[tuple[str, Any]]] | None = None

    @property
    def model(self) -> IdentifiedModel:
        """The model the group functions are evaluated with."""
        return self._model

    @model.setter
    def model(self, model: IdentifiedModel) -> None:
        if model is self._model:
            return
        self.ahead.settle()  # the samples planned so far were tested with the model they met
        self._model = model

    def levels(self) -> list[tuple[str, bool, dict[str, float]]]:
        """Each residual's name (``pair:G|H``, ``twins:A|B``), whether it alarmed, and each
        test's statistic over its threshold now."""
        named = self.named_streams()
        return [(name, stream.alarm is not None, levels) for (name, stream), levels
                in zip(named, self.ahead.levels([s for _, s in named]), strict=True)]

    def named_streams(self) -> list[tuple[str, ResidualStream]]:
        """Each residual's stream by its name, the pairs' then the twins'."""
        if self._labels is None:
            names = [g.name for g in self.system.groups]
            self._labels = ([(f"pair:{names[i]}|{names[j]}", (i, j)) for i, j in self.pairs],
                            [(f"twins:{key}", key) for key in self.twins])
        pairs, twins = self._labels
        return ([(name, self.pairs[key]) for name, key in pairs]
                + [(name, self.twins[key]) for name, key in twins])

    def _twin_whitener(self, a: str, b: str) -> Any:
        try:
            return self.model.pair(a, b).whitener
        except KeyError:
            return self.model.pair(b, a).whitener

    def _repeats(self, device: str, run_length: float) -> int:
        return freeze_repeats(run_length, self.model.repeat_probability.get(device, 0.0))

    # -- evidence --------------------------------------------------------------------------
    def matrix(self) -> np.ndarray:
        """The latched rule matrix now (under an unmeasured load, from the twins and their
        attribution: :func:`~dpfdi.rules.attribution.attributed_matrix`)."""
        size = len(self.system.groups)
        self.ahead.settle()
        if self.sets is not None:
            return attributed_matrix(size, self.sets, set(self.set_blocks.since),
                                     self.set_blocks.attributions())
        m = np.ones((size, size), dtype=np.int8)
        for (i, j), stream in self.pairs.items():
            if stream.alarm is not None:
                m[i, j] = m[j, i] = 0
        return m

    def disagreeing_pairs(self) -> set[frozenset[str]]:
        """Twin pairs whose comparison alarmed."""
        return {frozenset(key.split("|")) for key, s in self.twins.items() if s.alarm is not None}

    def suspicious(self, level: float = 0.5) -> bool:
        """Whether a sensor looks faulty: any test alarmed, or a statistic of a test that
        only a sensor can fail (twins, groups of one function) passed ``level`` of its
        threshold. Groups of different functions also part when the plant changes."""
        planned = self.ahead.suspicious(level)
        if planned is not None:
            return planned
        if self.frozen or self.out_of_range:
            return True
        for streams in (self.pairs.values(), self.twins.values()):
            for stream in streams:
                if stream.alarm is not None:
                    return True
        return any(s.peak > level for s in self._sensor_only)

    def model_mismatch(self) -> bool:
        """Some pair alarmed, but only pairs of different functions: no twin comparison,
        freeze or range alarm and no two groups of one function disagree (a sensor fault
        always parts its group from the twin group of the same function)."""
        if self.sets is not None:
            return False  # pairs of different functions are not tested
        matrix = self.matrix()
        devices = any(s.alarm is not None for s in self.twins.values())
        return bool((matrix == 0).any()) and not (
            devices or self.frozen or self.out_of_range or groups_disagree(matrix, self.system)
        )

    @property
    def model_checks_paused(self) -> bool:
        """Whether the pairs of groups of different functions wait for a new model."""
        return bool(self._paused)

    def pause_model_checks(self) -> None:
        """Stop testing pairs of groups of different functions (the model is adapted
        anew); every other test goes on. Their latched alarms are dropped."""
        self.ahead.settle()
        groups = self.system.groups
        self._paused = {(i, j) for i, j in self.pairs if groups[i].function != groups[j].function}
        for pair in self._paused:
            self.pairs[pair] = self._fresh(pair)
        self.first_pair_time = None

    def resume_model_checks(self) -> None:
        """Test the paused pairs again, from a fresh start, with the current model."""
        self.ahead.settle()
        for pair in self._paused:
            self.pairs[pair] = self._fresh(pair)
        self._paused = set()

    def _fresh(self, pair: tuple[int, int]) -> ResidualStream:
        names = [g.name for g in self.system.groups]
        return ResidualStream(self.model.pair(names[pair[0]], names[pair[1]]).whitener,
                              self._run_length)

    def frozen_devices(self) -> set[str]:
        """Devices whose freeze test alarmed."""
        return set(self.frozen)

    def several_faults(self) -> Decision | None:
        """An ambiguous decision when devices of both functions disagree with their twins
        under an unmeasured load (the load never parts twins: two faults), else None."""
        if self.sets is None:
            return None
        pairs = self.disagreeing_pairs()
        if len(sets_with_disagreeing_twins(self.system, self.sets, pairs)) < 2:
            return None
        moved = tuple(sorted({d for pair in pairs for d in pair} | set(self.frozen)))
        return Decision("ambiguous", None, None, moved,
                        f"devices of both functions disagree with their twins "
                        f"({', '.join(moved)}): more than one sensor is at fault")

    # -- data ------------------------------------------------------------------------------
    def expect(self, times: Sequence[float], readings: Sequence[Mapping[str, float]]) -> None:
        """Announce the next samples a replay will push (their reading mappings, the very
        objects): the group functions are evaluated over all of them at once
        (:mod:`~dpfdi.supervisor.lookahead`) and the tests planned over them
        (:mod:`~dpfdi.supervisor.ahead`); the tests' numbers do not change."""
        self.ahead.expect(times, readings)

    def push(self, time: float, reading: Mapping[str, float]) -> list[Evidence]:
        """Consume one sample (``nan`` or a missing key: no reading of that instrument)."""
        if self.ahead.quietly(time, reading):
            return []
        found: list[Evidence] = []
        values = []
        get, nan, isfinite = reading.get, math.nan, math.isfinite
        for device, check, freeze in self._device_tests:
            value = float(get(device, nan))
            if not isfinite(value):
                pass  # no reading: neither test sees it
            elif check is not None and check.update(value):
                if device not in self.out_of_range:
                    self.out_of_range[device] = time
                    found.append(Evidence("range", device, time, "range", time))
                value = math.nan
            elif freeze.update(value) and device not in self.frozen:
                self.frozen[device] = time
                self.set_blocks.parted({device}, set(), self.count, self.count)
                since = time - freeze.repeats / self.model.sample_rate
                found.append(Evidence("frozen", device, time, "freeze", since))
            values.append(value)
        index = self.count
        for key, first, second, spread, stream in self._twin_plan():
            x, y = values[first], values[second]
            ok = isfinite(x) and isfinite(y)
            alarm = stream.push_one((x - y) / spread if ok else 0.0, ok)
            if alarm is not None:
                self.set_blocks.parted(set(key.split("|")), set(), alarm.index, alarm.change_index)
                found.append(self._evidence("twins", key, alarm, time, index))
        self._buffer.append((time, tuple(values)))
        self.count += 1
        while self.count - self.delay - self.processed >= FRAME:
            found.extend(self._frame())
        for item in found:
            if item.kind == "pair":
                if self.sets is not None:
                    continue  # only twin groups are tested: no model checks to lead
                if self.first_pair_time is None or item.time < self.first_pair_time:
                    self.first_pair_time = item.time
            else:
                for device in item.key.split("|"):
                    self.device_since.setdefault(device, item.time)
        return found

    def _twin_plan(self) -> list[tuple[str, int, int, float, ResidualStream]]:
        """Each twin comparison's key, columns, spread and stream (the model's noise)."""
        noise = self.model.noise
        if self._twins_for is not noise:
            self._twins_for = noise
            self._twin_steps = [
                (f"{a}|{b}", self.devices.index(a), self.devices.index(b),
                 twin_spread(noise, a, b), self.twins[f"{a}|{b}"])
                for a, b in self.twin_keys
            ]
        return self._twin_steps

    def _evidence(self, kind: str, key: str, alarm: Any, time: float, index: int) -> Evidence:
        period = 1.0 / self.model.sample_rate
        change = time - (index - alarm.change_index) * period
        return Evidence(kind, key, time - (index - alarm.index) * period, alarm.test, change)

    def _frame(self) -> list[Evidence]:
        first, last = self.processed, self.processed + FRAME - 1
        self.processed += FRAME
        offset = self.count - len(self._buffer)  # global index of the buffer's first sample
        start = first - self.delay - offset
        if start < 0:
            # Centres within the first half-length of the record: no full window, invalid.
            invalid = np.zeros(FRAME, dtype=bool)
            for stream in self.pairs.values():
                stream.push(np.zeros(FRAME), invalid)
            size = len(self.system.groups)
            self.set_blocks.accumulate(np.zeros((size, FRAME)), [invalid] * size, first)
            return []
        tested = [pair for pair in self.pairs if pair not in self._paused]
        inputs = self._announced_frame(first)
        if inputs is None:
            window = list(self._buffer)[start : last + self.delay - offset + 1]
            inputs = frame_inputs(np.array([t for t, _ in window]),
                                  np.array([v for _, v in window], dtype=float),
                                  self.model, self.system, tested, self.delay)
        found = []
        names = [g.name for g in self.system.groups]
        for (i, j) in tested:
            stream = self.pairs[(i, j)]
            z, ok, weights = inputs.pairs[(i, j)]
            before = stream.index
            alarm = stream.push(z, ok, weights)
            if alarm is not None:
                time = float(inputs.times[alarm.index - before])
                change_offset = alarm.change_index - before
                change = time + (change_offset - (alarm.index - before)) / self.model.sample_rate
                found.append(Evidence("pair", f"{names[i]}|{names[j]}", time, alarm.test, change))
                self.set_blocks.parted(set(), {i, j}, alarm.index, alarm.change_index)
        if self.sets is not None:
            self.set_blocks.accumulate(inputs.values, inputs.group_ok, first)
        return found

    def _announced_frame(self, first: int) -> FrameInputs | None:
        """The frame's inputs from the announced samples, if they cover its window."""
        if self.ahead.lookahead is None:
            return None
        fresh = not self.ahead.lookahead.evaluated
        inputs = self.ahead.lookahead.frame(first, self.delay, self.model, self.system,
                                       self.ranges, list(self.pairs))
        if inputs is None and self.ahead.lookahead.model is not self.model:
            self.ahead.lookahead = None  # a new model: the evaluated functions no longer hold
        elif inputs is not None and fresh:
            # Each pair's stream prepares its stage 1 for the frames it will receive.
            firsts = self.ahead.lookahead.following(first)
            for pair, stream in self.pairs.items():
                stream.announce(FramePieces(self.ahead.lookahead, pair, firsts))
        return inputs

    # -- checkpoints -----------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """JSON-ready memory of every test and buffer."""
        self.ahead.settle()
        return {
            "count": self.count,
            "processed": self.processed,
            "buffer": [[t, [v if math.isfinite(v) else None for v in values]]
                       for t, values in self._buffer],
            "pairs": {f"{i},{j}": s.get_state() for (i, j), s in self.pairs.items()},
            "twins": {k: s.get_state() for k, s in self.twins.items()},
            "freeze": {d: t.get_state() for d, t in self.freeze.items()},
            "frozen": self.frozen,
            "out_of_range": self.out_of_range,
            "first_pair_time": self.first_pair_time,
            "device_since": self.device_since,
            "paused": [list(pair) for pair in sorted(self._paused)],
            "attribution": self.set_blocks.get_state(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output."""
        self.count = int(state["count"])
        self.processed = int(state["processed"])
        self.ahead.drop()
        self._buffer.clear()
        for t, values in state["buffer"]:
            self._buffer.append((float(t), tuple(math.nan if v is None else v for v in values)))
        for key, value in state["pairs"].items():
            i, j = (int(x) for x in key.split(","))
            self.pairs[(i, j)].set_state(value)
        for key, value in state["twins"].items():
            self.twins[key].set_state(value)
        for device, value in state["freeze"].items():
            self.freeze[device].set_state(value)
        self.frozen = {k: float(v) for k, v in state["frozen"].items()}
        self.out_of_range = {k: float(v) for k, v in state["out_of_range"].items()}
        self.first_pair_time = state.get("first_pair_time")
        self.device_since = {k: float(v) for k, v in state.get("device_since", {}).items()}
        self._paused = {(int(i), int(j)) for i, j in state.get("paused", [])}
        attribution = state.get("attribution")
        if attribution is not None:
            self.set_blocks.set_state(attribution)
