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
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np

from dpfdi.detect.freeze import MINIMUM_REPEATS, FreezeTest
from dpfdi.detect.range import RangeCheck
from dpfdi.detect.settings import DetectionSettings
from dpfdi.identify.model import IdentifiedModel
from dpfdi.identify.process_change import groups_disagree
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.redundancy.system import System
from dpfdi.rules.residuals import normalised_pair
from dpfdi.rules.sequential import RESIDUAL_TESTS
from dpfdi.supervisor.streams import ResidualStream

__all__ = ["Evidence", "Monitor"]

#: Samples evaluated together by the group functions.
FRAME = 10


@dataclass(frozen=True)
class Evidence:
    """One test's first alarm: ``kind`` is ``pair``, ``twins``, ``frozen`` or ``range``."""

    kind: str
    key: str
    time: float
    test: str
    change_time: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready representation."""
        return dict(vars(self))


class Monitor:
    """All the tests of one system, on line."""

    def __init__(
        self,
        model: IdentifiedModel,
        system: System,
        settings: DetectionSettings,
        ranges: Mapping[str, tuple[float, float]] | None = None,
    ) -> None:
        self.model = model
        self.system = system
        self.devices = system.instruments
        self.delay = model.smoother.margin
        pairs = list(combinations(range(len(system.groups)), 2))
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

    def _twin_whitener(self, a: str, b: str) -> Any:
        try:
            return self.model.pair(a, b).whitener
        except KeyError:
            return self.model.pair(b, a).whitener

    def _repeats(self, device: str, run_length: float) -> int:
        probability = self.model.repeat_probability.get(device, 0.0)
        if 0.0 < probability < 1.0:
            needed = math.ceil(math.log(run_length) / -math.log(probability))
            return max(MINIMUM_REPEATS, int(needed))
        return MINIMUM_REPEATS

    # -- evidence --------------------------------------------------------------------------
    def matrix(self) -> np.ndarray:
        """The latched rule matrix now."""
        size = len(self.system.groups)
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
        streams = [*self.pairs.values(), *self.twins.values()]
        return bool(self.frozen or self.out_of_range) or any(
            s.alarm is not None for s in streams
        ) or any(max(s.ratios.values()) > level for s in self._sensor_only)

    def model_mismatch(self) -> bool:
        """Some pair alarmed, but only pairs of different functions: no twin comparison,
        freeze or range alarm and no two groups of one function disagree (a sensor fault
        always parts its group from the twin group of the same function)."""
        matrix = self.matrix()
        devices = any(s.alarm is not None for s in self.twins.values())
        return bool((matrix == 0).any()) and not (
            devices or self.frozen or self.out_of_range or groups_disagree(matrix, self.system)
        )

    def frozen_devices(self) -> set[str]:
        """Devices whose freeze test alarmed."""
        return set(self.frozen)

    # -- data ------------------------------------------------------------------------------
    def push(self, time: float, reading: Mapping[str, float]) -> list[Evidence]:
        """Consume one sample (``nan`` or a missing key: no reading of that instrument)."""
        found: list[Evidence] = []
        values = []
        for device in self.devices:
            value = float(reading.get(device, math.nan))
            check = self.ranges.get(device)
            if check is not None and math.isfinite(value) and check.update(value):
                if device not in self.out_of_range:
                    self.out_of_range[device] = time
                    found.append(Evidence("range", device, time, "range", time))
                value = math.nan
            if math.isfinite(value) and self.freeze[device].update(value):
                if device not in self.frozen:
                    self.frozen[device] = time
                    since = time - self.freeze[device].repeats / self.model.sample_rate
                    found.append(Evidence("frozen", device, time, "freeze", since))
            values.append(value)
        index = self.count
        for key, first, second, spread, stream in self._twin_plan():
            x, y = values[first], values[second]
            ok = math.isfinite(x) and math.isfinite(y)
            alarm = stream.push_one((x - y) / spread if ok else 0.0, ok)
            if alarm is not None:
                found.append(self._evidence("twins", key, alarm, time, index))
        self._buffer.append((time, tuple(values)))
        self.count += 1
        while self.count - self.delay - self.processed >= FRAME:
            found.extend(self._frame())
        for item in found:
            if item.kind == "pair":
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
                 max(math.hypot(noise[a], noise[b]), 1e-12), self.twins[f"{a}|{b}"])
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
        rows = list(self._buffer)
        offset = self.count - len(rows)  # global index of rows[0]
        start = first - self.delay - offset
        if start < 0:
            # Centres within the first half-length of the record: no full window, invalid.
            invalid = np.zeros(FRAME, dtype=bool)
            for stream in self.pairs.values():
                stream.push(np.zeros(FRAME), invalid)
            return []
        window = rows[start : last + self.delay - offset + 1]
        times = np.array([t for t, _ in window])
        data = np.array([v for _, v in window], dtype=float)
        readings = np.nan_to_num(data)
        table = {"time": times, **{d: readings[:, k] for k, d in enumerate(self.devices)}}
        outputs = evaluate_groups(table, self.model, self.system)
        inner = slice(self.delay, self.delay + FRAME)
        missing = ~np.isfinite(data)
        group_ok = []
        for group in self.system.groups:
            columns = [self.devices.index(d) for d in group.devices]
            bad = missing[:, columns].any(axis=1).astype(float)
            kernel = np.ones(2 * self.delay + 1)
            group_ok.append(np.convolve(bad, kernel, mode="valid") == 0)
        found = []
        names = outputs.names
        for (i, j), stream in self.pairs.items():
            scale = self.model.pair(names[i], names[j]).scale
            normalised, weights = normalised_pair(outputs, self.model, i, j, scale)
            z = normalised[inner]
            ok = group_ok[i] & group_ok[j]
            before = stream.index
            alarm = stream.push(
                z, ok, None if weights is None else weights.piece(inner.start, inner.stop)
            )
            if alarm is not None:
                time = float(times[inner][alarm.index - before])
                change_offset = alarm.change_index - before
                change = time + (change_offset - (alarm.index - before)) / self.model.sample_rate
                found.append(Evidence("pair", f"{names[i]}|{names[j]}", time, alarm.test, change))
        return found

    # -- checkpoints -----------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """JSON-ready memory of every test and buffer."""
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
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output."""
        self.count = int(state["count"])
        self.processed = int(state["processed"])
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
