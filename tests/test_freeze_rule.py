"""One freeze-repeat rule for batch and stream, aware of an instrument's quantum."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dpfdi
from dpfdi.configuration import THRUSTER
from dpfdi.detect import DetectionSettings
from dpfdi.detect import freeze as freeze_module
from dpfdi.detect.freeze import MINIMUM_REPEATS, FreezeTest, freeze_repeats, repeat_probability
from dpfdi.identify import IdentifiedModel
from dpfdi.rules import devices
from dpfdi.supervisor import monitor


def test_the_rule_needs_p_to_the_repeats_below_one_false_alarm() -> None:
    for p in (0.01, 0.3, 0.9):
        repeats = freeze_repeats(1e6, p)
        assert repeats >= MINIMUM_REPEATS and p**repeats * 1e6 < 1.0
    assert freeze_repeats(1e6, 0.0) == MINIMUM_REPEATS
    assert freeze_repeats(1e6, 1.0) > 1e12  # a reading that always repeats is never stuck
    assert FreezeTest.for_run_length(1e6, noise=1.0, quantum=1.0).repeats == freeze_repeats(
        1e6, repeat_probability(1.0, 1.0))


def test_batch_and_stream_use_the_one_rule(
    model: IdentifiedModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    asked: list[float] = []

    def rule(run_length: float, probability: float) -> int:
        asked.append(probability)
        return freeze_module.freeze_repeats(run_length, probability)

    monkeypatch.setattr(devices, "freeze_repeats", rule)
    monkeypatch.setattr(monitor, "freeze_repeats", rule)
    chosen = replace(model, repeat_probability={**model.repeat_probability, "n_r": 0.5})
    table = dpfdi.simulate(duration=20.0, seed=2)
    devices.freeze_alarms(table, chosen, ["n_r"], 1e6)
    monitor.Monitor(chosen, THRUSTER, DetectionSettings())
    assert asked.count(0.5) == 2


def test_a_coarse_quantum_is_never_called_stuck_though_the_step_test_never_repeated() -> None:
    config = dpfdi.load_config()
    step = dpfdi.simulate(config, duration=600.0, seed=1)  # unquantised: no reading repeats
    plain = dpfdi.identify(step, config)
    text = config.model_dump(by_alias=True)
    for instrument in text["instruments"]:
        if instrument["name"] in ("n", "n_r"):
            instrument["quantum"] = 0.05  # ten times the noise: a steady speed reads constant
    coarse = dpfdi.PlantConfig.model_validate(text)
    model = dpfdi.identify(step, coarse)
    assert plain.repeat_probability["n"] < 1e-3 < 0.99 < model.repeat_probability["n"]
    steady = step.iloc[:300].copy()
    steady["n"] = np.round(steady["n"].mean() / 0.05) * 0.05  # 30 s at one reading
    assert devices.freeze_alarms(steady, model, ["n"], 1e9) == {}
    assert devices.freeze_alarms(steady, plain, ["n"], 1e9) != {}
