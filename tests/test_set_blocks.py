"""The twin sets' block means survive a checkpoint, packed or as numbers."""

from __future__ import annotations

import json
import math

import numpy as np

from dpfdi.configuration import THRUSTER
from dpfdi.rules.twin_sets import twin_sets
from dpfdi.supervisor.set_blocks import TwinSetBlocks


def _filled() -> TwinSetBlocks:
    blocks = TwinSetBlocks(THRUSTER, twin_sets(THRUSTER), 10.0)
    rng = np.random.default_rng(4)
    groups = len(THRUSTER.groups)
    for frame in range(30):
        ok = [np.ones(10, dtype=bool) for _ in range(groups)]
        if frame == 7:
            ok[0][3] = False  # a block with a missing reading: NaN
        blocks.accumulate(rng.normal(size=(groups, 10)), ok, 10 * frame)
    blocks.parted({"ia_r"}, set(), 120, 100)
    return blocks


def test_a_checkpoint_restores_the_block_means_exactly() -> None:
    original = _filled()
    restored = TwinSetBlocks(THRUSTER, twin_sets(THRUSTER), 10.0)
    restored.set_state(json.loads(json.dumps(original.get_state(), allow_nan=False)))
    assert restored.get_state() == original.get_state()
    first, _ = restored._blocks[0]
    assert len(first) == 30 and math.isnan(first[7]) and not math.isnan(first[6])
    assert restored.attributions() == original.attributions()


def test_a_checkpoint_with_the_block_means_as_numbers_is_read() -> None:
    original = _filled()
    state = original.get_state()
    state["blocks"] = {key: [[v if math.isfinite(v) else None for v in series]
                             for series in original._blocks[int(key)]]
                       for key in state["blocks"]}
    restored = TwinSetBlocks(THRUSTER, twin_sets(THRUSTER), 10.0)
    restored.set_state(json.loads(json.dumps(state)))
    assert restored.get_state() == original.get_state()


def test_frames_added_at_once_give_the_block_means_of_frames_added_one_by_one() -> None:
    rng = np.random.default_rng(5)
    groups = len(THRUSTER.groups)
    frames = []
    for _ in range(40):
        ok = [rng.random(10) > 0.02 for _group in range(groups)]
        frames.append((rng.normal(size=(groups, 10)), ok))
    for start, size in ((0, 10), (30, 10), (0, 7)):  # aligned, and not (frames of 7)
        one = TwinSetBlocks(THRUSTER, twin_sets(THRUSTER), 10.0)
        many = TwinSetBlocks(THRUSTER, twin_sets(THRUSTER), 10.0)
        cut = [(v[:, :size], [o[:size] for o in ok]) for v, ok in frames]
        for k, (values, ok) in enumerate(cut):
            one.accumulate(values, ok, start + k * size)
        many.accumulate_frames(cut[:25], start)
        many.accumulate_frames(cut[25:], start + 25 * size)
        assert many.get_state() == one.get_state()
        assert any(math.isnan(x) for x in one._blocks[0][0])
