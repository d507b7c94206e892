"""A recording read in blocks is the recording read cell by cell, sample for sample."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dpfdi.sources.stream as stream_module
from dpfdi.errors import InputDataError
from dpfdi.sources.blocks import Block, ReadingTable, Sample, Samples, in_blocks
from dpfdi.sources.stream import csv_samples

COLUMNS = ["ia", "n"]

#: Cells a recording may hold: numbers written in many ways, "no reading" in many ways,
#: and cells that are not numbers (those ``float`` and a fast parser could disagree on).
CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.sampled_from(["", " ", "nan", "NaN", "-nan", "nan()", "NaN(1)", "inf", "-Infinity",
                     " 1.5", "2.5 ", "1_0", "1e", ".", "+.5e-3", "0x1p3", "x", "(", "١",
                     '"3"', '"4\n5"', "1;2"]),
)


@st.composite
def recordings(draw: st.DrawFn) -> str:
    """The text of a CSV recording: a header, then rows, blank lines, short or long rows."""
    lines = ["time,ia,note,n"]
    for _ in range(draw(st.integers(0, 30))):
        kind = draw(st.sampled_from(["row"] * 8 + ["blank", "short", "long"]))
        if kind == "blank":
            lines.append("")
            continue
        cells = [draw(CELLS) for _ in range(4)]
        cells[2] = draw(st.sampled_from(["text", "a(b)", ""]))
        if kind == "short":
            cells = cells[: draw(st.integers(1, 3))]
        elif kind == "long":
            cells.append("9")
        lines.append(",".join(cells))
    ending = draw(st.sampled_from(["\n", "\r\n"]))
    return ending.join(lines) + draw(st.sampled_from(["", ending]))


def _comparable(samples: list[Sample]) -> list[tuple[object, ...]]:
    def number(x: float) -> object:
        return "nan" if math.isnan(x) else x

    return [(s.row, number(s.time), {k: number(v) for k, v in s.reading.items()}, s.problems)
            for s in samples]


def _read(path: Path, blocks: bool) -> list[Sample]:
    samples = csv_samples(path, COLUMNS)
    if not blocks:
        return list(samples)
    out: list[Sample] = []
    while (block := samples.block(3)) is not None:
        out.extend(block.sample(k) for k in range(len(block)))
    return out


@settings(max_examples=int(os.environ.get("DPFDI_PROPERTY_EXAMPLES", "150")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=recordings(), first=st.sampled_from([1, 2, 64]), size=st.sampled_from([1, 3, 4000]),
       blocks=st.booleans())
def test_a_recording_parsed_in_blocks_is_the_recording_read_cell_by_cell(
    text: str, first: int, size: int, blocks: bool, tmp_path: Path
) -> None:
    path = tmp_path / "recording.csv"
    path.write_bytes(text.encode())
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(stream_module, "_parsed", lambda *_: None)  # every cell checked
        expected = _comparable(_read(path, False))
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(stream_module, "FIRST_LINES", first)
        patch.setattr(stream_module, "BLOCK_LINES", size)
        assert _comparable(_read(path, blocks)) == expected


def test_a_plain_recording_is_parsed_in_blocks_of_arrays(tmp_path: Path) -> None:
    path = tmp_path / "recording.csv"
    path.write_text("time,ia,n\n" + "".join(f"{0.1 * k},{k},{-k}\n" for k in range(100)))
    parsed: list[int] = []
    original = stream_module._parsed

    def counted(*args: object) -> object:
        parsed.append(1)
        return original(*args)  # type: ignore[arg-type]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(stream_module, "_parsed", counted)
        block = csv_samples(path, COLUMNS).block(1000)
    assert block is not None and isinstance(block.readings, ReadingTable)
    assert len(block) == stream_module.FIRST_LINES and parsed == [1]
    assert block.sample(5) == Sample(7, 0.5, {"ia": 5.0, "n": -5.0})


def test_a_failure_comes_after_the_samples_before_it(tmp_path: Path) -> None:
    path = tmp_path / "recording.csv"
    path.write_text("time,ia,n\n0,1,2\n0.1,1,2\n0.2," + "7" * 200_000 + ",2\n0.3,1,2\n")
    samples = csv_samples(path, COLUMNS)
    assert [s.row for s in (next(samples), next(samples))] == [2, 3]
    with pytest.raises(InputDataError, match="malformed CSV: field larger"):
        next(samples)


def test_a_reading_table_makes_each_mapping_once_and_slices_are_views() -> None:
    table = ReadingTable(["ia", "n"], np.array([[1.0, 2.0], [3.0, math.nan], [5.0, 6.0]]))
    assert table[1] is table[1] and table[1:][0] is table[1] and table[-1] == {"ia": 5.0,
                                                                               "n": 6.0}
    assert table[1:3].same(table[1:][:2]) and not table[1:3].same(table[0:2])
    assert len(table[2:1]) == 0 and table[::2] == [table[0], table[2]]
    with pytest.raises(IndexError):
        table[3]
    np.testing.assert_array_equal(table[1:].array(["n", "va", "ia"]),
                                  [[math.nan, math.nan, 3.0], [6.0, math.nan, 5.0]])
    assert table.renamed({"ia": "current"})[0] == {"current": 1.0, "n": 2.0}


def test_any_stream_in_blocks_is_the_same_samples() -> None:
    samples = [Sample(k, 0.1 * k, {"ia": float(k)}, ("odd",) if k % 2 else ())
               for k in range(10)]

    def failing() -> object:
        yield from samples[:7]
        raise InputDataError("x.csv", "malformed")

    stream = in_blocks(failing())  # type: ignore[arg-type]
    first = stream.block(3)
    assert first is not None and [first.sample(k) for k in range(3)] == samples[:3]
    assert [next(stream) for _ in range(4)] == samples[3:7]
    with pytest.raises(InputDataError):
        stream.block(3)
    joined = Block.joined([Block.of(samples[:4]), Block.of(samples[4:])])
    assert [joined.sample(k) for k in range(10)] == samples
    assert joined.piece(3, 6).problems == {0: ("odd",), 2: ("odd",)}
    renamed = Samples(iter([Block.of(samples)])).renamed({"ia": "current"})
    assert next(renamed).reading == {"current": 0.0}
