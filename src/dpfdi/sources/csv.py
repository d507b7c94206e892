"""Read and write thruster recordings as CSV, validating every cell.

Schema: a header line ``time,sp_q,ia,ia_r,va,va_r,n,n_r`` (SI units: s, N·m, A,
V, rev/s; ``_r`` marks the redundant instrument), then one row per sample with
strictly increasing time. Extra columns are kept and ignored by the diagnosis.
Any violation raises :class:`~dpfdi.errors.InputDataError` naming the file, the
line and the column.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from dpfdi.errors import InputDataError
from dpfdi.sensors.instruments import COLUMNS

__all__ = ["read_recording", "write_recording"]


def read_recording(
    path: str | Path,
    required: Sequence[str] = COLUMNS,
    *,
    delimiter: str = ",",
    time_column: str = "time",
    time_format: str = "seconds",
) -> pd.DataFrame:
    """Read a recording and check it: columns present, every cell a finite number,
    time strictly increasing.

    ``time_column`` holds seconds, or ISO 8601 dates and times with ``time_format``
    ``"iso"`` (``2024-05-01T12:00:00.5``, one time zone throughout); the table's
    ``time`` column is then seconds since the first sample. Line numbers in errors
    count the header as line 1.
    """
    name = str(path)
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            rows = list(csv.reader(handle, delimiter=delimiter))
    except FileNotFoundError:
        raise InputDataError(name, "file not found") from None
    except IsADirectoryError:
        raise InputDataError(name, "is a directory, expected a CSV file") from None
    except UnicodeDecodeError:
        raise InputDataError(name, "not a text file (expected UTF-8 CSV)") from None
    except OSError as error:
        raise InputDataError(name, f"cannot read: {error.strerror}") from None
    except csv.Error as error:
        raise InputDataError(name, f"malformed CSV: {error}") from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise InputDataError(name, f"file is empty; expected a header {','.join(required)}")
    header = [cell.strip() for cell in rows[0]]
    missing = [column for column in required if column not in header]
    if missing:
        raise InputDataError(
            name,
            f"missing column {missing[0]!r}; expected the header {','.join(required)}",
            row=1,
        )
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if duplicated:
        raise InputDataError(name, f"column {duplicated[0]!r} appears twice", row=1)
    body = rows[1:]
    while body and not any(cell.strip() for cell in body[-1]):
        body.pop()
    if not body:
        raise InputDataError(name, "no data rows after the header")
    width = len(header)
    for offset, row in enumerate(body):
        if len(row) != width:
            raise InputDataError(
                name, f"has {len(row)} fields, expected {width} as in the header", row=offset + 2
            )
    columns: dict[str, object] = {}
    for position, column in enumerate(header):
        cells = [row[position].strip() for row in body]
        if column == time_column and time_format == "iso":
            columns["time"] = _iso_seconds(cells, name, column)
            continue
        values = pd.to_numeric(pd.Series(cells), errors="coerce").to_numpy(float)
        if column in required:
            bad = ~np.isfinite(values)
            if bad.any():
                index = int(np.argmax(bad))
                cell = cells[index]
                if cell == "":
                    reason = "empty cell, expected a number"
                elif cell.lower() == "nan":
                    reason = "NaN, expected a finite number"
                elif np.isnan(values[index]):
                    reason = f"{cell!r} is not a number"
                else:
                    reason = f"{cell!r} is not finite, expected a finite number"
                raise InputDataError(name, reason, row=index + 2, column=column)
            columns["time" if column == time_column else column] = values
        else:
            columns[column] = values if np.isfinite(values).all() else pd.Series(cells)
    table = pd.DataFrame(columns)
    time = table["time"].to_numpy(float)
    steps = np.diff(time)
    if (steps <= 0).any():
        index = int(np.argmax(steps <= 0)) + 1
        raise InputDataError(
            name,
            f"time {time[index]:g} does not increase (previous row has {time[index - 1]:g})",
            row=index + 2,
            column=time_column,
        )
    return table


def _iso_seconds(cells: Sequence[str], name: str, column: str) -> np.ndarray:
    """ISO 8601 dates and times as seconds since the first."""
    stamps = []
    for index, cell in enumerate(cells):
        try:
            stamps.append(datetime.fromisoformat(cell))
        except ValueError:
            raise InputDataError(name, f"{cell!r} is not an ISO 8601 date and time, e.g. "
                                 "2024-05-01T12:00:00.5", row=index + 2, column=column) from None
        if (stamps[-1].tzinfo is None) != (stamps[0].tzinfo is None):
            raise InputDataError(name, f"{cell!r} mixes times with and without a time zone",
                                 row=index + 2, column=column)
    first = stamps[0]
    return np.array([(stamp - first).total_seconds() for stamp in stamps], dtype=float)


def write_recording(table: pd.DataFrame, path: str | Path) -> None:
    """Write a recording in the schema's column order, full precision."""
    ordered = [c for c in COLUMNS if c in table.columns] + [
        c for c in table.columns if c not in COLUMNS
    ]
    table[ordered].to_csv(path, index=False, float_format="%.10g")
