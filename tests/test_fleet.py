"""One supervisor process watching several thrusters, columns prefixed by thruster."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

import dpfdi.application.runner as runner_module
from dpfdi.application.runner import run
from dpfdi.configuration import THRUSTER
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response, StepTest, simulate
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources.stream import table_samples
from dpfdi.state import unpack
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.fleet import Fleet
from dpfdi.supervisor.lookahead import Lookahead
from dpfdi.supervisor.options import TrackingOptions
from dpfdi.supervisor.scheduler import Supervisor, SupervisorOptions


def vessel_table(first: Response, second: Response, faults: dict[str, list[str]]) -> pd.DataFrame:
    parts = []
    for name, plant, seed in (("T1", first, 1), ("T2", second, 2)):
        table = measure(plant, [parse_fault(f) for f in faults.get(name, [])], seed=seed)
        parts.append(table.drop(columns="time").add_prefix(f"{name}."))
    return pd.concat([pd.DataFrame({"time": first.time}), *parts], axis=1)


def fleet(model: IdentifiedModel, tracking: TrackingOptions | None = None) -> Fleet:
    return Fleet({
        name: Supervisor(THRUSTER, model, options=SupervisorOptions(
            source=name, confirmation_time=30.0, tracking=tracking))
        for name in ("T1", "T2")
    })


def samples(table: pd.DataFrame):  # type: ignore[no-untyped-def]
    return lambda: table_samples(table)


def test_events_and_alarms_name_the_thruster_and_the_sensor(
    model: IdentifiedModel, supervision_run: Response, tmp_path: Path
) -> None:
    other = simulate(StepTest(levels=(0.6, 0.2, 0.9, -0.5, 0.4), dwell=30.0), 300.0)
    table = vessel_table(supervision_run, other, {"T2": ["n:gain=1.04@100"]})
    watcher = fleet(model)
    with Store(tmp_path / "vessel.db") as store:
        run(samples(table), watcher, store)
        verdicts = store.verdicts()
        alarms = store.alarms()
        events = store.events()
    assert [(v.source, v.faulty_device) for v in verdicts] == [("T2", "n")]
    assert [(a.source, a.sensor, a.kind) for a in alarms] == [("T2", "n", "sensor-fault")]
    assert {e.source for e in events} == {"T1", "T2"}
    assert watcher.supervisors["T1"].phase.value == "supervising"
    signals = {s.variable for s in watcher.latest}
    assert "T1.shaft_speed" in signals and "T2.armature_current" in signals


@pytest.mark.parametrize("tracking", [None, TrackingOptions(adaptation_time=60.0)])
def test_the_fleet_resumes_from_its_checkpoint(
    model: IdentifiedModel, supervision_run: Response, tmp_path: Path,
    tracking: TrackingOptions | None,
) -> None:
    other = simulate(StepTest(levels=(0.5, 0.8, 0.3), dwell=40.0), 300.0)
    table = vessel_table(supervision_run, other, {"T1": ["va_r:bias=30@150"]})
    whole = tmp_path / "whole.db"
    with Store(whole) as store:
        run(samples(table), fleet(model, tracking), store)
    split = tmp_path / "split.db"

    def first_half():  # type: ignore[no-untyped-def]
        for k, sample in enumerate(samples(table)()):
            if k == 1550:
                return
            yield sample

    with Store(split) as store:
        run(first_half, fleet(model, tracking), store)
    with Store(split) as store:
        summary = run(samples(table), fleet(model, tracking), store)
    assert summary.resumed_from == 1550
    with Store(whole) as a, Store(split) as b:
        assert [(e.time, e.source, e.message) for e in a.events()] == [
            (e.time, e.source, e.message) for e in b.events()]
        adapted = [(e.source, e.data.get("reason")) for e in a.events()
                   if e.kind == "identification"]
        if tracking is None:
            assert adapted == []
        else:
            # Both adapt first; T2, adapted for 60 s on its first level, meets its second
            # level (0.8) and its functions part with every twin agreeing: adapted anew.
            assert sorted(adapted[:2]) == [("T1", None), ("T2", None)]
            assert {source for source, reason in adapted if reason == "model mismatch"} <= {"T2"}
        if tracking is None:
            assert [(v.source, v.faulty_device) for v in a.verdicts()] == [("T1", "va_r")]
        assert [x.to_dict() for x in a.alarms()] == [x.to_dict() for x in b.alarms()]


@pytest.mark.parametrize("tracking", [None, TrackingOptions(adaptation_time=60.0)])
def test_a_vessel_replay_read_ahead_gives_the_sample_by_sample_record(
    model: IdentifiedModel, supervision_run: Response, tmp_path: Path,
    tracking: TrackingOptions | None, monkeypatch: pytest.MonkeyPatch,
) -> None:
    other = simulate(StepTest(levels=(0.5, 0.8, 0.3), dwell=40.0), 300.0)
    table = vessel_table(supervision_run, other, {"T1": ["va_r:bias=30@150"]})
    stepped = fleet(model, tracking)
    events = []
    for sample in table_samples(table):
        stepped.step(sample.time, sample.reading)
        events.extend(stepped.drain())
    evaluated: list[int] = []
    evaluate = Lookahead._evaluate

    def counted(self: Lookahead, *args: object) -> object:
        evaluated.append(self.anchor)
        return evaluate(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(Lookahead, "_evaluate", counted)
    monkeypatch.setattr(runner_module, "READ_AHEAD", 600)  # several chunks in 300 s
    replayed = fleet(model, tracking)
    with Store(tmp_path / "vessel.db") as store:
        run(samples(table), replayed, store)
        stored = store.events()
    assert len(evaluated) >= 2 * 4  # each thruster's monitor evaluated chunks read ahead
    assert sorted((e.time, e.source, e.message) for e in stored) == sorted(
        (e.time, e.source, e.message) for e in events)
    # The group functions of a chunk at once differ from frame by frame in the last bits.
    replayed_state, stepped_state = (_leaves(f.get_state()["thrusters"])
                                     for f in (replayed, stepped))
    assert [x for x in replayed_state if not _number(x)] == [
        x for x in stepped_state if not _number(x)]
    assert [x for x in replayed_state if _number(x)] == pytest.approx(
        [x for x in stepped_state if _number(x)], rel=1e-9, abs=1e-9, nan_ok=True)


def _number(leaf: object) -> bool:
    return isinstance(leaf, float | int) and not isinstance(leaf, bool)


def _leaves(state: object) -> list[object]:
    """A state's keys and leaves in order (the packed arrays' numbers)."""
    if isinstance(state, dict) and "float64" in state:
        return list(unpack(state).ravel().tolist())
    if isinstance(state, dict):
        return [item for key in sorted(state) for item in [key, *_leaves(state[key])]]
    if isinstance(state, list | tuple):
        return [item for value in state for item in _leaves(value)]
    return [state]
