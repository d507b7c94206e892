"""Sample streams for the supervisor: CSV or Parquet replay, or a live simulation.

A stream yields :class:`Sample` objects in file order — never reordered. Per the
plant's rules a NaN or empty cell is "no reading" of that instrument; a cell
that is not a number is also no reading, and is reported (row and column) so
nothing is lost silently. A file without the needed columns is refused at once.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterator, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, NamedTuple, Protocol

from dpfdi.errors import ConfigError, InputDataError

__all__ = ["Sample", "csv_samples", "open_source", "parquet_samples", "table_samples"]


class Sample(NamedTuple):
    """One row: its position (1-based line or row number), time and readings (immutable,
    and cheap to make: a recording replayed as fast as possible makes one per row)."""

    row: int
    time: float
    reading: dict[str, float]
    problems: tuple[str, ...] = ()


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
) -> Iterator[Sample]:
    """Stream a CSV recording (the header is line 1), written as ``recording`` says
    (the configuration's ``[recording]``: separator, time column, seconds or ISO 8601).

    Irregular times need no resampling here: the supervisor fills a short gap at its
    period and calls a long one a communication loss.
    """
    name = str(path)
    try:
        handle = open(path, encoding="utf-8", newline="")
    except OSError as error:
        raise InputDataError(name, f"cannot read: {error.strerror}") from None
    with handle:
        try:
            yield from _csv_rows(name, handle, columns, recording)
        except UnicodeDecodeError:
            raise InputDataError(name, "not a text file (expected UTF-8 CSV)") from None
        except csv.Error as error:
            raise InputDataError(name, f"malformed CSV: {error}") from None


def _csv_rows(
    name: str, handle: Any, columns: Sequence[str], recording: RecordingFormat | None = None
) -> Iterator[Sample]:
    """The samples of an open CSV file; a short row's missing cells are no reading."""
    separator = recording.separator if recording is not None else ","
    time_column = recording.time if recording is not None else "time"
    iso = recording is not None and recording.time_format == "iso"
    origin: datetime | None = None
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
    positions = {c: header.index(c) for c in needed}
    width = len(header)
    plain = list(positions.items()) if not iso else None
    for line, cells in enumerate(reader, start=2):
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
        if len(cells) < len(header):
            problems.append(f"{name}: row {line} has {len(cells)} of the header's "
                            f"{len(header)} fields; the missing cells are no reading")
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
