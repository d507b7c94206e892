"""The historian keeps one row per source and time and reads back exactly what was written."""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dpfdi.store import SCHEMA_VERSION, SignalSample, Store, StoreError
from dpfdi.store.historian import CONVERSION_BATCH
from dpfdi.store.migrations import APPLICATION_ID, MIGRATIONS

Row = tuple[Any, ...]


def reference(
    batches: Iterable[Sequence[Row]], source: str | None = None, variable: str | None = None,
    start: float | None = None, end: float | None = None,
) -> list[Row]:
    """What the historian returns: the last write per (source, variable, time), filtered and
    sorted by source, variable and time, a missing value as ``None``."""
    last: dict[tuple[str, str, float], Row] = {}
    for batch in batches:
        for time, row_source, row_variable, value, quality, origin in batch:
            key = (row_source, row_variable, float(time))
            missing = value is None or math.isnan(value)
            last[key] = (float(time), row_source, row_variable, None if missing else float(value),
                         quality, origin)
    kept = [row for key, row in last.items()
            if (source is None or key[0] == source) and (variable is None or key[1] == variable)
            and (start is None or key[2] >= start) and (end is None or key[2] <= end)]
    return sorted(kept, key=lambda row: (row[1], row[2], row[0]))


def comparable(samples: Iterable[SignalSample]) -> list[Row]:
    """Samples with NaN as ``None``, so that equal lists compare equal."""
    rows = []
    for sample in samples:
        assert isinstance(sample, SignalSample) and isinstance(sample.value, float)
        value = None if math.isnan(sample.value) else sample.value
        rows.append((sample.time, sample.source, sample.variable, value, sample.quality,
                     sample.origin))
    return rows


def thruster_second(time: float, source: str, alarm: bool = False) -> list[Row]:
    """One second of a thruster's historian: readings, validated signals and test levels."""
    rows: list[Row] = [(time, source, f"sensor:{name}", 10.0 * k + time, "raw", "instrument")
                       for k, name in enumerate(("ia", "ia_r", "n", "n_r"))]
    rows += [(time, source, name, None if name == "u" else 0.5 * time, "good", "measured")
             for name in ("ia", "n", "u")]
    rows += [(time, source, f"test:pair:a|b:{test}", 0.1 * time, "alarm" if alarm else "good",
              "test") for test in ("mean", "cusum")]
    return rows


def counts(path: Path) -> tuple[int, int]:
    """Rows of the historian and its layouts in the file."""
    connection = sqlite3.connect(path)
    try:
        rows = connection.execute("SELECT count(*) FROM signal_rows").fetchone()[0]
        layouts = connection.execute("SELECT count(*) FROM signal_layouts").fetchone()[0]
    finally:
        connection.close()
    return int(rows), int(layouts)


FILTERS = [
    {}, {"source": "T2"}, {"variable": "sensor:n"},
    {"source": "T1", "variable": "test:pair:a|b:mean"},
    {"start": 3.0}, {"end": 2.0}, {"start": 2.0, "end": 4.0}, {"source": "T1", "start": 5.0},
    {"source": "T2", "variable": "ia", "start": 1.0, "end": 1.0}, {"variable": "absent"},
    {"source": "absent"}, {"start": 100.0},
]


@pytest.mark.parametrize("filters", FILTERS, ids=lambda f: ",".join(f) or "all")
def test_many_variables_and_times_read_back_sorted_and_filtered(
    tmp_path: Path, filters: dict[str, Any],
) -> None:
    batches = [[row for source in ("T2", "T1", "vessel") for row in thruster_second(t, source)]
               for t in (4.0, 0.0, 1.0, 6.0, 2.0, 3.0, 5.0)]
    with Store(tmp_path / "vessel.db") as store:
        assert not store.has_signals()
        for batch in batches:
            assert store.record_signals(batch) == len(batch)
        assert store.has_signals()
        assert comparable(store.signals(**filters)) == reference(batches, **filters)
    assert counts(tmp_path / "vessel.db") == (21, 1)


def test_one_row_per_source_and_time_and_a_new_layout_only_when_a_quality_changes(
    tmp_path: Path,
) -> None:
    path = tmp_path / "vessel.db"
    with Store(path) as store:
        store.record_signals([row for t in range(600) for row in thruster_second(t, "T1")])
        assert counts(path) == (600, 1)
        store.record_signals([row for t in range(600, 700) for row in thruster_second(t, "T1",
                                                                                      alarm=True)])
        assert counts(path) == (700, 2)
        levels = store.signals("T1", "test:pair:a|b:cusum", start=598.0, end=601.0)
        assert [(s.time, s.quality) for s in levels] == [
            (598.0, "good"), (599.0, "good"), (600.0, "alarm"), (601.0, "alarm")]
        assert [s.value for s in levels] == pytest.approx([59.8, 59.9, 60.0, 60.1])


def test_a_rewrite_replaces_its_samples_and_keeps_the_other_variables(tmp_path: Path) -> None:
    first = thruster_second(1.0, "T1") + thruster_second(2.0, "T1")
    rewrite = [(1.0, "T1", "sensor:ia", 99.0, "raw", "instrument"),
               (1.0, "T1", "test:pair:a|b:mean", 1.5, "alarm", "test"),
               (1.0, "T1", "ia", 7.0, "bad", "substituted"),
               (1.0, "T1", "ia", 8.0, "suspect", "estimated")]  # the last one given wins
    added = [(2.0, "T1", "torque", 3.0, "good", "estimated"), (1, "T1", "u", 4.0, "good", "x")]
    with Store(tmp_path / "vessel.db") as store:
        store.record_signals(first)
        store.record_signals(rewrite)
        store.record_signals(added)
        assert comparable(store.signals()) == reference([first, rewrite, added])
        (ia,) = store.signals("T1", "ia", start=1.0, end=1.0)
        assert (ia.value, ia.quality, ia.origin) == (8.0, "suspect", "estimated")
        assert [s.time for s in store.signals("T1", "torque")] == [2.0]
        assert len(store.signals("T1", start=1.0, end=1.0)) == 9
        # a second run over the same times replaces every sample it writes again
        store.record_signals(first)
        assert comparable(store.signals()) == reference([first, rewrite, added, first])


def test_missing_and_infinite_values_round_trip(tmp_path: Path) -> None:
    rows = [(1.0, "T1", "a", None, "bad", "measured"), (1.0, "T1", "b", math.nan, "bad", "x"),
            (1.0, "T1", "c", math.inf, "good", "x"), (1.0, "T1", "d", -0.0, "good", "x"),
            (1.0, "T1", "e", 5, "good", "x"), (1.0, "T1", "f", 1e-300, "good", "x")]
    with Store(tmp_path / "vessel.db") as store:
        store.record_signals(rows)
        samples = store.signals()
    assert [s.variable for s in samples] == ["a", "b", "c", "d", "e", "f"]
    assert math.isnan(samples[0].value) and math.isnan(samples[1].value)
    assert [s.value for s in samples[2:]] == [math.inf, 0.0, 5.0, 1e-300]
    assert math.copysign(1.0, samples[3].value) == -1.0
    assert all(type(s.value) is float and type(s.time) is float for s in samples)


def test_a_bad_sample_writes_nothing(tmp_path: Path) -> None:
    good = (1.0, "T1", "ia", 1.0, "good", "measured")
    with Store(tmp_path / "vessel.db") as store:
        with pytest.raises(StoreError, match="a signal sample is"):
            store.record_signals([good, (1.0, "T1", "n", 1.0)])
        with pytest.raises(StoreError, match="not a number"):
            store.record_signals([good, (2.0, "T1", "n", "high", "good", "measured")])
        with pytest.raises(StoreError, match="are text"):
            store.record_signals([good, (2.0, "T1", None, 1.0, "good", "measured")])
        with pytest.raises(StoreError, match="NOT NULL"):
            store.record_signals([good, (None, "T1", "n", 1.0, "good", "measured")])
        assert not store.has_signals() and store.signals() == []


def test_a_rolled_back_layout_is_not_reused(tmp_path: Path) -> None:
    with Store(tmp_path / "vessel.db") as store:
        with pytest.raises(RuntimeError), store.transaction():
            store.record_signals([(1.0, "T1", "a", 1.0, "good", "measured")])
            raise RuntimeError("undone")
        store.record_signals([(2.0, "T1", "b", 2.0, "bad", "substituted")])
        store.record_signals([(3.0, "T1", "a", 3.0, "good", "measured")])
        assert comparable(store.signals()) == [(3.0, "T1", "a", 3.0, "good", "measured"),
                                               (2.0, "T1", "b", 2.0, "bad", "substituted")]


def test_a_reader_sees_the_layouts_a_writer_adds_later(tmp_path: Path) -> None:
    path = tmp_path / "vessel.db"
    with Store(path) as writer, Store(path) as reader:
        writer.record_signals(thruster_second(1.0, "T1"))
        assert len(reader.signals("T1")) == 9
        writer.record_signals(thruster_second(2.0, "T1", alarm=True))
        with Store(path) as other:
            other.record_signals([(2.0, "T1", "torque", 1.0, "good", "estimated")])
        writer.record_signals([(2.0, "T1", "n", 0.0, "bad", "substituted")])
        expected = reference([thruster_second(1.0, "T1"), thruster_second(2.0, "T1", alarm=True),
                              [(2.0, "T1", "torque", 1.0, "good", "estimated")],
                              [(2.0, "T1", "n", 0.0, "bad", "substituted")]])
        assert comparable(reader.signals()) == expected


def plans(store: Store, **filters: Any) -> list[str]:
    """The query plan of each statement ``store.signals(**filters)`` runs."""
    statements: list[str] = []
    store._connection.set_trace_callback(statements.append)
    try:
        store.signals(**filters)
    finally:
        store._connection.set_trace_callback(None)
    selects = [sql for sql in statements if "signal_rows" in sql]
    assert selects
    return [" / ".join(row[3] for row in store._connection.execute(f"EXPLAIN QUERY PLAN {sql}"))
            for sql in selects]


def test_a_trend_reads_only_the_time_range_of_its_source(tmp_path: Path) -> None:
    with Store(tmp_path / "vessel.db") as store:
        store.record_signals([row for t in range(10) for source in ("T1", "T2")
                              for row in thruster_second(t, source)])
        (trend,) = plans(store, source="T1", variable="ia", start=5.0)
        assert trend == "SEARCH signal_rows USING PRIMARY KEY (source=? AND time>?)"
        (window,) = plans(store, start=5.0, end=8.0)
        assert "SEARCH signal_rows USING PRIMARY KEY (source=? AND time>? AND time<?)" in window
        assert "SCAN signal_rows" not in window


def old_store(path: Path, rows: Sequence[Row]) -> None:
    """A store of the previous schema version whose historian holds ``rows``."""
    connection = sqlite3.connect(path)
    for statements in MIGRATIONS[:SCHEMA_VERSION - 1]:
        for statement in statements:
            assert isinstance(statement, str)
            connection.execute(statement)
    connection.executemany("INSERT OR REPLACE INTO signals (time, source, variable, value, "
                           "quality, origin) VALUES (?, ?, ?, ?, ?, ?)", rows)
    connection.execute("INSERT INTO events (time, kind, source, message) VALUES "
                       "(1.0, 'state', 'T1', 'before the migration')")
    connection.execute(f"PRAGMA user_version = {SCHEMA_VERSION - 1}")
    connection.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    connection.commit()
    connection.close()


def test_an_older_store_keeps_its_historian_in_the_new_form(tmp_path: Path) -> None:
    path = tmp_path / "old.db"
    # more samples than one conversion batch, and a time split between two batches
    rows = [row for t in range(6000) for row in thruster_second(float(t), "T1", t >= 1000)]
    rows += [(5.0, "T2", "ia", None, "bad", "substituted"), (2.5, "T1", "n", 1.0, "good", "x")]
    assert len(rows) > CONVERSION_BATCH and CONVERSION_BATCH % 9 != 0
    old_store(path, rows)
    with Store(path) as store:
        assert comparable(store.signals()) == reference([rows])
        assert [e.message for e in store.events()] == ["before the migration"]
        store.record_signals([(5.0, "T2", "n", 2.0, "good", "measured"),
                              (3.0, "T1", "sensor:ia", -1.0, "raw", "instrument")])
        expected = reference([rows, [(5.0, "T2", "n", 2.0, "good", "measured"),
                                     (3.0, "T1", "sensor:ia", -1.0, "raw", "instrument")]])
        assert comparable(store.signals()) == expected
    connection = sqlite3.connect(path)
    try:
        assert connection.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        names = {row[0] for row in connection.execute("SELECT name FROM sqlite_master")}
    finally:
        connection.close()
    assert {"signal_rows", "signal_layouts"} <= names
    assert not {"signals", "signals_by_time"} & names
    # the layouts of T1 good and alarmed, of T2 at 5 s (then with n), and of T1 at 2.5 s
    assert counts(path) == (6000 + 2, 5)


def test_an_older_store_without_signals_migrates(tmp_path: Path) -> None:
    path = tmp_path / "old.db"
    old_store(path, [])
    with Store(path) as store:
        assert not store.has_signals() and store.signals() == []
        store.record_signals(thruster_second(1.0, "T1"))
        assert comparable(store.signals()) == reference([thruster_second(1.0, "T1")])


samples = st.tuples(
    st.sampled_from([0.0, 1.0, 2.0, 2.5, 1e9]), st.sampled_from(["T1", "T2", "vessel"]),
    st.sampled_from(["ia", "n", "sensor:ia", "test:pair:a|b:mean"]),
    st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5)),
    st.sampled_from(["good", "suspect", "alarm"]), st.sampled_from(["measured", "test"]),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches=st.lists(st.lists(samples, max_size=25), max_size=6),
       filters=st.fixed_dictionaries({}, optional={
           "source": st.sampled_from(["T1", "T2"]), "variable": st.sampled_from(["ia", "n"]),
           "start": st.sampled_from([1.0, 2.0]), "end": st.sampled_from([2.0, 2.5])}))
def test_any_sequence_of_writes_reads_back_as_the_last_write_per_sample(
    batches: list[list[Row]], filters: dict[str, Any],
) -> None:
    with Store(":memory:") as store:
        for batch in batches:
            assert store.record_signals(batch) == len(batch)
        assert comparable(store.signals()) == reference(batches)
        assert comparable(store.signals(**filters)) == reference(batches, **filters)
        assert store.has_signals() == any(batches)


frames = st.builds(
    lambda time, source, variables: (time, source, tuple((v, q, o) for v, _, q, o in variables),
                                     [value for _, value, _, _ in variables]),
    st.sampled_from([0.0, 1.0, 2.0, 2.5]), st.sampled_from(["T1", "T2"]),
    st.lists(st.tuples(st.sampled_from(["ia", "n", "sensor:ia", "test:pair:a|b:mean"]),
                       st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
                       st.sampled_from(["good", "alarm"]), st.sampled_from(["raw", "test"])),
             max_size=5),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batches=st.lists(st.lists(frames, max_size=6), max_size=5))
def test_frames_are_stored_as_their_samples(batches: list[list[Any]]) -> None:
    """A source's samples at one time written as one frame (the supervisor's way) are
    stored as written one by one: over stored rows, beside another frame at the same
    time, or naming a variable twice."""
    with Store(":memory:") as by_frame, Store(":memory:") as by_sample:
        for batch in batches:
            rows = [(time, source, name, value, quality, origin)
                    for time, source, layout, values in batch
                    for (name, quality, origin), value in zip(layout, values, strict=True)]
            assert by_frame.record_frames(batch) == by_sample.record_signals(rows) == len(rows)
        assert comparable(by_frame.signals()) == comparable(by_sample.signals())


def test_a_frame_without_one_value_per_variable_writes_nothing(tmp_path: Path) -> None:
    with Store(tmp_path / "s.db") as store:
        with pytest.raises(StoreError, match="one value per variable"):
            store.record_frames([(1.0, "T1", (("ia", "good", "raw"),), [1.0]),
                                 (2.0, "T1", (("ia", "good", "raw"),), [1.0, 2.0])])
        assert not store.has_signals()
