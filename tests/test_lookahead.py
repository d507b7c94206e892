"""A replay read ahead gives the tests the numbers of the frame-by-frame evaluation
(the group functions of many frames at once, the pairs' stage 1 of many blocks at once)."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dpfdi.application.runner as runner_module
import dpfdi.supervisor.ahead as ahead_module
import dpfdi.supervisor.monitor as monitor_module
import dpfdi.supervisor.quiet as quiet_module
import dpfdi.supervisor.streams as streams_module
from dpfdi.application.runner import run
from dpfdi.configuration import THRUSTER, default_config
from dpfdi.errors import InputDataError
from dpfdi.identify import identify
from dpfdi.plant import StepTest, simulate
from dpfdi.scenario import SUPERVISION_PROFILE
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources.stream import Sample
from dpfdi.store.sqlite import Store
from dpfdi.supervisor.monitor import FRAME, Monitor
from dpfdi.supervisor.options import TrackingOptions
from dpfdi.supervisor.scheduler import Supervisor


@pytest.fixture(scope="module")
def replay() -> tuple[object, list[float], list[dict[str, float]]]:
    model = identify(measure(simulate(StepTest(), 600.0), seed=1), THRUSTER)
    table = measure(simulate(SUPERVISION_PROFILE, 200.0), [parse_fault("ia_r:bias=200@150")],
                    seed=2)
    columns = list(THRUSTER.instruments)
    readings = [dict(zip(columns, row, strict=True)) for row in table[columns].to_numpy()]
    readings[700]["n"] = math.nan  # a missing reading inside an announced chunk
    return model, table["time"].tolist(), readings


def _run(model: object, times: list[float], readings: list[dict[str, float]],
         chunk: int | None, skip: int | None = None) -> tuple[list[object], list[dict]]:
    config = default_config()
    monitor = Monitor(model, config.system(), config.detection(),  # type: ignore[arg-type]
                      {"ia": (-5000.0, 5000.0)})
    evidence, ratios = [], []
    for k, (time, reading) in enumerate(zip(times, readings, strict=True)):
        if chunk is not None and k % chunk == 0:
            monitor.expect(times[k : k + chunk], readings[k : k + chunk])
        pushed = dict(reading) if k == skip else reading  # another mapping: not announced
        evidence.extend(monitor.push(time, pushed))
        ratios.append({name: dict(levels) for name, _, levels in monitor.levels()})
    return evidence, ratios


@pytest.mark.parametrize(("chunk", "skip"), [(600, None), (137, None), (600, 905)])
def test_announced_samples_give_the_frame_by_frame_numbers(
    replay: tuple[object, list[float], list[dict[str, float]]], chunk: int, skip: int | None,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    model, times, readings = replay
    evidence, ratios = _run(model, times, readings, None)
    alone = []  # frames evaluated one by one
    original = monitor_module.frame_inputs
    monkeypatch.setattr(monitor_module, "frame_inputs",
                        lambda *a, **k: alone.append(1) or original(*a, **k))
    prepared = []  # blocks whose stage 1 was computed with others
    prepare = streams_module.prepare_blocks
    monkeypatch.setattr(streams_module, "prepare_blocks",
                        lambda *a: prepared.append(len(blocks := prepare(*a))) or blocks)
    ahead_evidence, ahead_ratios = _run(model, times, readings, chunk, skip)
    # Every frame from the announcements, but those from the foreign sample to the next
    # announcement (then the look-ahead is dropped).
    expected = 0 if skip is None else (-(-skip // chunk) * chunk - skip) // FRAME
    assert abs(len(alone) - expected) <= 1
    # Both pairs' stage 1 (blocks of 8 and 16 samples) for their blocks after the first
    # announcement (at the start a stream has no history to continue).
    blocks = (len(times) - chunk) * (1 / 8 + 1 / 16)
    assert sum(prepared) >= (0.9 if skip is None else 0.5) * blocks
    assert [e.kind for e in evidence] == ["twins", "pair"]
    assert ahead_evidence == evidence
    for held, ahead in zip(ratios, ahead_ratios, strict=True):
        for key, values in held.items():
            for name, value in values.items():
                assert ahead[key][name] == pytest.approx(value, rel=1e-9, abs=1e-9)
    assert np.isfinite([v for r in ahead_ratios for s in r.values() for v in s.values()]).all()


def test_a_replay_read_ahead_fails_after_the_samples_before_the_failure(
    replay: tuple[object, list[float], list[dict[str, float]]], tmp_path: Path
) -> None:
    model, times, readings = replay
    config = default_config()
    supervisor = Supervisor.from_config(config, model)  # type: ignore[arg-type]

    def samples() -> Iterator[Sample]:
        for row, (time, reading) in enumerate(zip(times[:700], readings, strict=False), 1):
            yield Sample(row, time, reading)
        raise InputDataError("recording.csv", "malformed CSV: line contains NUL", row=702)

    with Store(tmp_path / "store.db") as store, pytest.raises(InputDataError, match="NUL"):
        run(samples, supervisor, store)
    assert supervisor.last_time == times[699]


def _numbers(state: object) -> list[float]:
    """Every number of a checkpoint, in order (packed arrays unpacked)."""
    from dpfdi.state import unpack

    if isinstance(state, dict):
        if set(state) == {"shape", "float64"}:
            return np.asarray(unpack(state), dtype=float).ravel().tolist()
        return [x for key in sorted(state) for x in _numbers(state[key])]
    if isinstance(state, list | tuple):
        return [x for item in state for x in _numbers(item)]
    if isinstance(state, bool) or state is None or isinstance(state, str):
        return []
    return [float(state)]  # type: ignore[arg-type]


@pytest.mark.parametrize("stop", [599, 1003, 2000])
def test_samples_planned_at_once_leave_the_memory_of_samples_tested_one_by_one(
    replay: tuple[object, list[float], list[dict[str, float]]], stop: int,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The monitor plans the announced samples up to the first evidence (the twins' alarm
    near 150 s, the pair's after it); read at any sample, its memory is the memory of the
    same samples pushed one by one. At the record's start the pairs' stage 1 cannot be
    prepared yet: they are pushed frame by frame on a copy."""
    model, times, readings = replay
    config = default_config()
    planned = []
    original = ahead_module.plan_span
    monkeypatch.setattr(ahead_module, "plan_span",
                        lambda *a: (span := original(*a)) and planned.append(span.stop) or span)
    frame_by_frame = []
    push_frames = quiet_module.push_frames
    monkeypatch.setattr(quiet_module, "push_frames",
                        lambda *a: frame_by_frame.append(len(a[1])) or push_frames(*a))

    def memory(chunk: int | None) -> dict[str, object]:
        monitor = Monitor(model, config.system(), config.detection(),  # type: ignore[arg-type]
                          {"ia": (-5000.0, 5000.0)})
        for k in range(stop):
            if chunk is not None and k % chunk == 0:
                monitor.expect(times[k : k + chunk], readings[k : k + chunk])
            monitor.push(times[k], readings[k])
        return monitor.get_state()

    alone = memory(None)
    assert not planned
    ahead = memory(600)
    assert sum(planned) >= 0.5 * stop  # most samples, from the fourth frame on
    # The first few seconds only: one short span for each pair.
    assert 0 < len(frame_by_frame) <= 2 and max(frame_by_frame) <= (
        quiet_module.UNPREPARED_SPAN // FRAME)
    assert len(_numbers(ahead)) == len(_numbers(alone))
    np.testing.assert_allclose(_numbers(ahead), _numbers(alone), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(("tracking", "chunk"), [(False, 3000), (True, 600), (True, 137)])
def test_a_replay_read_ahead_writes_the_store_of_a_replay_sample_by_sample(
    replay: tuple[object, list[float], list[dict[str, float]]], tmp_path: Path,
    tracking: bool, chunk: int, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """As fast as possible a replay reads ahead, its monitor plans the samples, and the
    supervisor takes those that only need keeping at once; at a speed, every sample is
    stepped alone. Both write the same events, alarms, historian and checkpoint."""
    model, times, readings = replay
    config = default_config()
    monkeypatch.setattr(runner_module, "READ_AHEAD", chunk)
    options = TrackingOptions(adaptation_time=60.0, period=10.0) if tracking else None

    def samples() -> Iterator[Sample]:
        for row, (time, reading) in enumerate(zip(times, readings, strict=True), 1):
            yield Sample(row, time, reading)

    def stored(speed: float | None) -> tuple[list[object], ...]:
        supervisor = Supervisor.from_config(config, model, tracking=options)  # type: ignore[arg-type]
        with Store(tmp_path / f"{speed}.db") as store:
            run(samples, supervisor, store, speed=speed, checkpoint_every=None)
            return ([(e.time, e.kind, e.message) for e in store.events()],
                    [a.to_dict() for a in store.alarms()],
                    [s[:3] + s[4:] for s in store.signals()],
                    [s.value for s in store.signals()],
                    _numbers(store.load_state("supervisor")["supervisor"]))

    taken = []
    original = runner_module.take_quiet
    monkeypatch.setattr(runner_module, "take_quiet",
                        lambda *a: taken.append(n := original(*a)) or n)
    ahead = stored(None)
    assert sum(taken) > 0.4 * len(times)  # many samples taken at once
    alone = stored(1e9)  # at a speed: no reading ahead
    assert ahead[0] == alone[0] and any(kind == "verdict" for _, kind, _ in ahead[0])
    assert ahead[1] == alone[1] and ahead[2] == alone[2]
    np.testing.assert_allclose(ahead[3], alone[3], rtol=1e-9, atol=1e-9)
    assert len(ahead[4]) == len(alone[4])
    np.testing.assert_allclose(ahead[4], alone[4], rtol=1e-9, atol=1e-9)


def test_whether_a_fault_was_suspected_before_samples_taken_at_once(
    replay: tuple[object, list[float], list[dict[str, float]]],
) -> None:
    """The tracker's question before each of the samples a supervisor takes at once is
    answered for all of them (the planned levels), as asked before each one by one."""
    model, times, readings = replay
    config = default_config()

    def monitor() -> Monitor:
        return Monitor(model, config.system(), config.detection(),  # type: ignore[arg-type]
                       {"ia": (-5000.0, 5000.0)})

    alone, ahead = monitor(), monitor()
    asked = []  # before each sample pushed one by one
    for time, reading in zip(times, readings, strict=True):
        asked.append(alone.suspicious(0.3))
        alone.push(time, reading)
    ahead.expect(times, readings)
    k, answers = 0, []
    while k < len(times):
        n = min(7, ahead.ahead.quiet_ahead())
        if n:
            answers.append((k, n, ahead.ahead.suspicious_over(n, 0.3)))
            assert ahead.ahead.take(times[k : k + n], readings[k : k + n])
            k += n
        else:
            ahead.push(times[k], readings[k])
            k += 1
    assert len(answers) > 100
    assert [any(asked[k : k + n]) for k, n, _ in answers] == [a for _, _, a in answers]
    assert any(a for _, _, a in answers) and not all(a for _, _, a in answers)


@st.composite
def damaged(draw: st.DrawFn, base: list[tuple[float, dict[str, float]]]
            ) -> list[tuple[float, dict[str, float]]]:
    """The replay's samples with what a logger and a sensor do to them."""
    samples = [(t, dict(r)) for t, r in base]
    columns = sorted(samples[0][1])
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["nan", "frozen", "bias", "gap", "repeat"]))
        row = draw(st.integers(1, len(samples) - 60))
        column = draw(st.sampled_from(columns))
        if kind == "nan":
            samples[row][1][column] = math.nan
        elif kind == "frozen":
            for _, reading in samples[row : row + draw(st.integers(2, 60))]:
                reading[column] = samples[row][1][column]
        elif kind == "bias":
            size = draw(st.sampled_from([0.5, 0.05])) * abs(samples[row][1][column]) + 1.0
            for _, reading in samples[row:]:
                reading[column] += size
        elif kind == "gap":
            del samples[row : row + draw(st.sampled_from([3, 25]))]
        else:
            samples.insert(row, (samples[row - 1][0], dict(samples[row][1])))
    return samples


@settings(max_examples=int(os.environ.get("DPFDI_PROPERTY_EXAMPLES", "6")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), tracking=st.booleans(), chunk=st.sampled_from([3000, 600, 97]))
def test_any_replay_read_ahead_writes_the_store_of_the_replay_sample_by_sample(
    replay: tuple[object, list[float], list[dict[str, float]]], data: st.DataObject,
    tracking: bool, chunk: int, tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """Faults, frozen readings, missing readings, gaps and repeated times: whatever the
    recording, reading ahead changes no event, alarm, historian value or checkpoint."""
    model, times, readings = replay
    samples = data.draw(damaged(list(zip(times, readings, strict=True))))
    config = default_config()
    options = TrackingOptions(adaptation_time=60.0) if tracking else None
    folder = tmp_path_factory.mktemp("replay")

    def stored(speed: float | None) -> tuple[list[object], ...]:
        supervisor = Supervisor.from_config(config, model, tracking=options)  # type: ignore[arg-type]
        with Store(folder / f"{speed}.db") as store:
            run(lambda: (Sample(k, t, r) for k, (t, r) in enumerate(samples, 1)),
                supervisor, store, speed=speed, checkpoint_every=None)
            return ([(e.time, e.kind, e.message) for e in store.events()],
                    [a.to_dict() for a in store.alarms()],
                    [s[:3] + s[4:] for s in store.signals()],
                    [s.value for s in store.signals()],
                    _numbers(store.load_state("supervisor")["supervisor"]))

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(runner_module, "READ_AHEAD", chunk)
        ahead = stored(None)
    alone = stored(1e9)
    assert ahead[0] == alone[0] and ahead[1] == alone[1] and ahead[2] == alone[2]
    np.testing.assert_allclose(ahead[3], alone[3], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ahead[4], alone[4], rtol=1e-9, atol=1e-9)


def test_a_run_resumes_from_a_checkpoint_written_before_any_historian_record(
    replay: tuple[object, list[float], list[dict[str, float]]], tmp_path: Path
) -> None:
    """A stream whose first rows have no valid time checkpoints no historian record yet;
    the next run resumes from it."""
    model, times, readings = replay
    config = default_config()
    rows = [Sample(k, math.nan, readings[k]) for k in range(3)]
    rows += [Sample(4 + k, times[k], readings[k]) for k in range(50)]
    with Store(tmp_path / "store.db") as store:
        first = run(lambda: iter(rows[:3]), Supervisor.from_config(config, model),  # type: ignore[arg-type]
                    store)
        assert first.samples == 3 and store.load_state("supervisor")["last_record"] is None
        resumed = run(lambda: iter(rows), Supervisor.from_config(config, model),  # type: ignore[arg-type]
                      store)
        assert resumed.resumed_from == 3 and resumed.samples == len(rows)
        assert store.load_state("supervisor")["last_record"] == times[40]  # once a second
