"""Under an unmeasured load, on line: each twin set's block means and attribution.

Only twin groups are tested then (:func:`~dpfdi.rules.twin_sets.twin_sets`); when a
set parts, :func:`~dpfdi.rules.attribution.attribute` tells which twin moved from the
block means of each twin group minus the other function's reference, kept here block by
block as the monitor's frames arrive, with the set's first alarm and its onset.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dpfdi.redundancy.system import System
from dpfdi.rules.attribution import Attribution, AttributionSettings, attribute
from dpfdi.rules.twin_sets import attribution_block, references
from dpfdi.state import pack, unpack

__all__ = ["TwinSetBlocks"]

#: Attribution blocks kept: the fit's history, the horizon and a margin.
KEPT_BLOCKS = AttributionSettings().history + 600


class TwinSetBlocks:
    """The twin sets' block means, first alarms and attributions (by first group)."""

    def __init__(self, system: System, sets: list[tuple[int, int]] | None,
                 sample_rate: float) -> None:
        self.system = system
        self.sets = sets
        self.block = attribution_block(sample_rate)
        self._references = references(system, sets) if sets else {}
        #: Per twin set: block means of each twin group minus the other function, from
        #: global block ``_block_base`` on; the running block; the first alarm and onset.
        self._blocks: dict[int, tuple[list[float], list[float]]] = {
            s: ([], []) for s, _ in sets or []
        }
        self._running: dict[int, list[float]] = {s: [0.0, 0.0, 0.0] for s, _ in sets or []}
        self._block_base = 0
        self.since: dict[int, tuple[int, int]] = {}
        self._cache: dict[int, tuple[tuple[int, int, int], Attribution]] = {}

    def attributions(self) -> dict[int, Attribution]:
        """Each parted twin set's attribution with the blocks known now (by first group)."""
        out = {}
        settings = AttributionSettings()
        for s, (_, change) in self.since.items():
            first, second = self._blocks[s]
            onset = change // self.block - self._block_base
            key = (len(first), onset, self._block_base)
            cached = self._cache.get(s)
            if cached is not None and cached[0] == key:
                out[s] = cached[1]
                continue
            if onset < 0 or len(first) <= onset:
                continue
            verdict = attribute(np.array(first), np.array(second), onset, settings)[-1]
            self._cache[s] = (key, verdict)
            out[s] = verdict
        return out

    def parted(self, devices: set[str], groups: set[int], alarm: int, change: int) -> None:
        """Record a twin set's first alarm (by sample index) and its onset."""
        for first, second in self.sets or []:
            members = set(self.system.groups[first].devices) | set(
                self.system.groups[second].devices)
            if members & devices or {first, second} & groups:
                self.since[first] = min(self.since.get(first, (alarm, change)), (alarm, change))

    def accumulate(self, values: np.ndarray, ok: list[np.ndarray], start: int) -> None:
        """Add a frame's group values (global sample index ``start`` on) to the blocks."""
        for s, (a, b) in self._references.items():
            second = next(t for f, t in self.sets or [] if f == s)
            reference = (values[a] + values[b]) / 2.0
            u, v = values[s] - reference, values[second] - reference
            good = ok[s] & ok[second] & ok[a] & ok[b]
            running = self._running[s]
            firsts, seconds = self._blocks[s]
            # As floats: the same sums, without an array element's cost at every sample.
            for k, (x, y, kept) in enumerate(zip(u.tolist(), v.tolist(), good.tolist(),
                                                 strict=True)):
                if kept:
                    running[0] += x
                    running[1] += y
                    running[2] += 1.0
                if (start + k + 1) % self.block == 0:
                    complete = running[2] == self.block
                    firsts.append(running[0] / self.block if complete else math.nan)
                    seconds.append(running[1] / self.block if complete else math.nan)
                    running[:] = [0.0, 0.0, 0.0]
            excess = len(firsts) - KEPT_BLOCKS
            if excess > 0:
                del firsts[:excess], seconds[:excess]
                if s == next(iter(self._references)):
                    self._block_base += excess

    def accumulate_frames(self, frames: list[tuple[np.ndarray, list[np.ndarray]]],
                          start: int) -> None:
        """Add consecutive frames' group values (the first from global sample ``start``):
        whole blocks at once, in the order :meth:`accumulate` adds their samples."""
        values = np.concatenate([v for v, _ in frames], axis=1) if frames else None
        if values is None or start % self.block or values.shape[1] % self.block:
            for k, (frame, ok) in enumerate(frames):
                self.accumulate(frame, ok, start + k * frame.shape[1])
            return
        groups = len(frames[0][1])
        ok = [np.concatenate([good[g] for _, good in frames]) for g in range(groups)]
        blocks = values.shape[1] // self.block
        for s, (a, b) in self._references.items():
            second = next(t for f, t in self.sets or [] if f == s)
            reference = (values[a] + values[b]) / 2.0
            good = (ok[s] & ok[second] & ok[a] & ok[b]).reshape(blocks, self.block)
            sums = []
            for series in (values[s] - reference, values[second] - reference):
                kept = np.where(good, series.reshape(blocks, self.block), 0.0)
                total = 0.0 + kept[:, 0]
                for column in range(1, self.block):
                    total = total + kept[:, column]
                sums.append(total)
            complete = good.sum(axis=1) == self.block
            firsts, seconds = self._blocks[s]
            firsts.extend(np.where(complete, sums[0] / self.block, math.nan).tolist())
            seconds.extend(np.where(complete, sums[1] / self.block, math.nan).tolist())
            excess = len(firsts) - KEPT_BLOCKS
            if excess > 0:
                del firsts[:excess], seconds[:excess]
                if s == next(iter(self._references)):
                    self._block_base += excess

    def get_state(self) -> dict[str, Any]:
        """JSON-ready memory (the block means packed: thousands of them at each checkpoint)."""
        return {
            "base": self._block_base,
            "blocks": {str(k): [pack(np.array(series, dtype=float)) for series in pair]
                       for k, pair in self._blocks.items()},
            "running": {str(k): v for k, v in self._running.items()},
            "since": {str(k): list(v) for k, v in self.since.items()},
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output (also of checkpoints that wrote the block
        means as numbers, NaN as null)."""
        self._block_base = int(state["base"])
        for key, pair in state["blocks"].items():
            self._blocks[int(key)] = tuple(  # type: ignore[assignment]
                unpack(series).tolist() if isinstance(series, dict)
                else [math.nan if v is None else float(v) for v in series] for series in pair)
        self._running = {int(k): [float(x) for x in v] for k, v in state["running"].items()}
        self.since = {int(k): (int(v[0]), int(v[1])) for k, v in state["since"].items()}
        self._cache.clear()
