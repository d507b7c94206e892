"""Sample streams for the supervisor: CSV or Parquet replay, or a live simulation.

A stream yields :class:`Sample` objects in file order — never reordered. Per the
plant's rules a NaN or empty cell is "no reading" of that instrument; a cell
that is not a number is also no reading, and is reported (row and column) so
nothing is lost silently. A file without the needed columns is refused at once.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Iterator, Sequence
from datetime import datetime
from itertools import chain, islice
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np

from dpfdi.errors import ConfigError, InputDataError
from dpfdi.sources.blocks import Block, ReadingTable, Sample, Samples, gathered

__all__ = ["Sample", "Samples", "csv_samples", "open_source", "parquet_samples",
           "table_samples"]

#: Lines of a CSV file parsed at once: a small first block (the command checks the
#: header by reading one sample), then large ones.
FIRST_LINES = 64
BLOCK_LINES = 4000


class RecordingFormat(Protocol):
    """How a CSV recording is written (the configuration's ``[recording]``)."""

    @property
    def separator(self) -> str:
        """The field separator."""
        ...

    @property
    def time(self) -> str:
        """The time column."""
        ...

    @property
    def time_format(self) -> str:
        """``seconds`` or ``iso``."""
        ...


def _number(text: str) -> float | None:
    cell = text.strip()
    if cell == "" or cell.lower() == "nan":
        return math.nan
    try:
        return float(cell)
    except ValueError:
        return None


def csv_samples(
    path: str | Path, columns: Sequence[str], recording: RecordingFormat | None = None
) -> Samples:
    """Stream a CSV recording (the header is line 1), written as ``recording`` says
    (the configuration's ``[recording]``: separator, time column, seconds or ISO 8601).

    Irregular times need no resampling here: the supervisor fills a short gap at its
    period and calls a long one a communication loss.
    """
    return Samples(_csv_file(str(path), columns, recording))


def _csv_file(name: str, columns: Sequence[str],
              recording: RecordingFormat | None) -> Iterator[Block]:
    try:
        handle = open(name, encoding="utf-8", newline="")
    except OSError as error:
        raise InputDataError(name, f"cannot read: {error.strerror}") from None
    with handle:
        try:
            yield from _csv_blocks(name, handle, columns, recording)
        except UnicodeDecodeError:
            raise InputDataError(name, "not a text file (expected UTF-8 CSV)") from None
        except csv.Error as error:
            raise InputDataError(name, f"malformed CSV: {error}") from None


class _Layout(NamedTuple):
    """Where a CSV file's columns are, and how its time is written."""

    name: str
    header: list[str]
    positions: dict[str, int]  # the time column first
    time_column: str
    iso: bool

    @property
    def readings(self) -> list[str]:
        """The columns of a sample's reading."""
        return [c for c in self.positions if c != self.time_column]


def _csv_blocks(
    name: str, handle: Any, columns: Sequence[str], recording: RecordingFormat | None = None
) -> Iterator[Block]:
    """The samples of an open CSV file in blocks; a short row's missing cells are no
    reading. A block of plain numbers is parsed at once (:func:`_parsed`); any block
    with a cell that is not one (or a blank line, a short row) is read cell by cell, and
    so is the rest of a file with a quote (a quoted cell may span lines)."""
    separator = recording.separator if recording is not None else ","
    time_column = recording.time if recording is not None else "time"
    iso = recording is not None and recording.time_format == "iso"
    reader = csv.reader(handle, delimiter=separator)
    try:
        header = [cell.strip() for cell in next(reader)]
    except StopIteration:
        raise InputDataError(name, "file is empty; expected a header") from None
    needed = [time_column, *columns]
    missing = [c for c in needed if c not in header]
    if missing:
        raise InputDataError(
            name, f"missing column {missing[0]!r}; expected {','.join(needed)}", row=1
        )
    layout = _Layout(name, header, {c: header.index(c) for c in needed}, time_column, iso)
    line = 2
    if iso:
        yield from _gathered(_checked(layout, reader, line), layout)
        return
    size = FIRST_LINES
    while True:
        lines = list(islice(handle, size))
        size = BLOCK_LINES
        if not lines:
            return
        text = "".join(lines)
        if '"' in text:  # quoted cells: the rest of the file cell by cell
            yield from _gathered(_checked(layout, csv.reader(chain(lines, handle),
                                                             delimiter=separator), line),
                                 layout)
            return
        values = None if "(" in text or max(map(len, lines)) > csv.field_size_limit() else (
            _parsed(text, layout, separator))  # (float refuses "nan(…)", csv a long field)
        if values is not None and len(values) == len(lines):
            yield Block(range(line, line + len(lines)), values[:, 0].tolist(),
                        ReadingTable(layout.readings, values[:, 1:]), {})
        else:
            yield from _gathered(_checked(layout, csv.reader(lines, delimiter=separator),
                                          line), layout)
        line += len(lines)


def _parsed(text: str, layout: _Layout, separator: str) -> Any:
    """The time and readings of every line of ``text`` (lines × columns, the time first),
    each cell a number or ``nan`` as ``float`` reads it; None when a cell is not (or a
    row is short or long), to be read cell by cell."""
    import pyarrow as pa
    import pyarrow.csv as arrow_csv

    names = [f"c{k}" for k in range(len(layout.header))]
    picked = [names[p] for p in layout.positions.values()]
    try:
        table = arrow_csv.read_csv(
            io.BytesIO(text.encode()),
            read_options=arrow_csv.ReadOptions(column_names=names, use_threads=False),
            parse_options=arrow_csv.ParseOptions(delimiter=separator),
            convert_options=arrow_csv.ConvertOptions(
                include_columns=picked, column_types=dict.fromkeys(picked, pa.float64()),
                null_values=[], strings_can_be_null=False))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None
    return np.column_stack([table.column(c).to_numpy() for c in picked])


def _gathered(samples: Iterator[Sample], layout: _Layout) -> Iterator[Block]:
    """Samples read cell by cell, as blocks (those before a failure, then the failure)."""
    columns = layout.readings
    return gathered(samples, BLOCK_LINES, lambda chunk: _block(chunk, columns))


def _block(samples: list[Sample], columns: list[str]) -> Block:
    values = np.array([[s.reading[c] for c in columns] for s in samples], dtype=float)
    return Block([s.row for s in samples], [s.time for s in samples],
                 ReadingTable(columns, values.reshape(len(samples), len(columns))),
                 {k: s.problems for k, s in enumerate(samples) if s.problems})


def _checked(layout: _Layout, rows: Iterator[list[str]], first: int) -> Iterator[Sample]:
    """The samples of CSV rows numbered from ``first``, every cell checked: one that is
    not a number is no reading, and a problem of the sample."""
    name, header, positions, time_column, iso = layout
    origin: datetime | None = None
    width = len(header)
    plain = list(positions.items()) if not iso else None
    for line, cells in enumerate(rows, start=first):
        if plain is not None and len(cells) >= width:
            # A complete row of numbers (``float`` reads "nan" and spaces as _number
            # does): no cell needs a second look.
            try:
                numbers = {column: float(cells[position]) for column, position in plain}
            except ValueError:
                pass
            else:
                time = numbers.pop(time_column)
                yield Sample(line, time, numbers)
                continue
        if not any(cell.strip() for cell in cells):
            continue
        problems = []
        if len(cells) < width:
            problems.append(f"{name}: row {line} has {len(cells)} of the header's "
                            f"{width} fields; the missing cells are no reading")
        values: dict[str, float] = {}
        for column, position in positions.items():
            text = cells[position] if position < len(cells) else ""
            if iso and column == time_column:
                try:
                    stamp = datetime.fromisoformat(text.strip())
                    origin = origin or stamp
                    values[column] = (stamp - origin).total_seconds()
                except (ValueError, TypeError):
                    problems.append(f"{name}: row {line}, column {column!r}: {text.strip()!r} "
                                    "is not an ISO 8601 date and time")
                    values[column] = math.nan
                continue
            value = _number(text)
            if value is None:
                problems.append(f"{name}: row {line}, column {column!r}: {text.strip()!r} is "
                                "not a number; taken as no reading")
                value = math.nan
            values[column] = value
        time = values.pop(time_column)
        yield Sample(line, time, values, tuple(problems))


def parquet_samples(path: str | Path, columns: Sequence[str]) -> Iterator[Sample]:
    """Stream a Parquet recording with the same columns as the CSV schema."""
    import pyarrow.parquet as parquet

    name = str(path)
    try:
        source = parquet.ParquetFile(path)
    except (OSError, ValueError) as error:
        raise InputDataError(name, f"not a readable Parquet file: {error}") from None
    needed = ["time", *columns]
    present = set(source.schema_arrow.names)
    missing = [c for c in needed if c not in present]
    if missing:
        raise InputDataError(name, f"missing column {missing[0]!r}; expected {','.join(needed)}")
    row = 0
    for batch in source.iter_batches(columns=needed):
        data = {c: batch.column(c).to_pylist() for c in needed}
        for k in range(batch.num_rows):
            row += 1
            values = {c: math.nan if data[c][k] is None else float(data[c][k]) for c in needed}
            time = values.pop("time")
            yield Sample(row, time, values)


def table_samples(table: Any) -> Iterator[Sample]:
    """Stream a table in memory (a simulation's): a ``time`` column and the readings.

    >>> import pandas as pd
    >>> next(table_samples(pd.DataFrame({"time": [0.0], "ia": [1.0]})))
    Sample(row=1, time=0.0, reading={'ia': 1.0}, problems=())
    """
    for row, record in enumerate(table.to_dict("records"), start=1):
        time = float(record.pop("time"))
        yield Sample(row, time, {str(k): float(v) for k, v in record.items()})


def open_source(
    spec: str,
    columns: Sequence[str],
    simulate: Callable[[str], Iterator[Sample]] | None = None,
    recording: RecordingFormat | None = None,
) -> Callable[[], Iterator[Sample]]:
    """A factory of fresh iterators for ``csv:PATH``, ``parquet:PATH`` or ``sim:PROFILE``;
    ``recording`` is how a CSV file is written."""
    kind, colon, target = spec.partition(":")
    if not colon or not target:
        raise ConfigError(f"--source {spec!r}: expected csv:PATH, parquet:PATH or sim:PROFILE")
    if kind == "csv":
        return lambda: csv_samples(target, columns, recording)
    if kind == "parquet":
        return lambda: parquet_samples(target, columns)
    if kind == "sim" and simulate is not None:
        return lambda: simulate(target)
    raise ConfigError(f"--source {spec!r}: unknown kind {kind!r}; expected csv, parquet or sim")
