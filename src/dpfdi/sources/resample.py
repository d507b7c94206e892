"""Irregular samples on a uniform grid, bridging gaps up to a limit.

A logger that writes every second but now and then two seconds apart, or a historian
that records on change, gives samples at irregular times; the model and its tests run
on a uniform grid. Each column is interpolated linearly between its neighbouring
samples; a gap longer than ``largest_gap`` is refused, naming its row, rather than
filled with a line the plant never followed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from dpfdi.checks import positive
from dpfdi.errors import InputDataError

__all__ = ["resample"]


def resample(
    table: pd.DataFrame, sample_rate: float, largest_gap: float, source: str = "<table>",
    time_column: str = "time",
) -> pd.DataFrame:
    """The recording on the grid ``time[0] + k / sample_rate``, numeric columns only.

    Rows in errors count the header as row 1, as in the file; ``time_column`` is the
    time's name there.

    >>> table = pd.DataFrame({"time": [0.0, 1.0, 3.0, 4.0], "q": [0.0, 1.0, 3.0, 4.0]})
    >>> resample(table, 1.0, 2.5)["q"].tolist()
    [0.0, 1.0, 2.0, 3.0, 4.0]
    >>> resample(table, 1.0, 1.5)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    dpfdi.errors.InputDataError: <table>: row 4, column 'time': a gap of 2 s after 1 s, ...
    """
    rate = positive("resample", "sample_rate", sample_rate)
    limit = positive("resample", "largest_gap", largest_gap)
    time = table["time"].to_numpy(float)
    steps = np.diff(time)
    long = np.flatnonzero(steps > limit)
    if long.size:
        k = int(long[0])
        raise InputDataError(source, f"a gap of {steps[k]:g} s after {time[k]:g} s, longer than "
                             f"the largest gap bridged ({limit:g} s)", row=k + 3,
                             column=time_column)
    count = int(np.floor((time[-1] - time[0]) * rate + 1e-9)) + 1
    grid = time[0] + np.arange(count) / rate
    columns: dict[str, np.ndarray] = {"time": grid}
    for column in table.columns:
        if column != "time" and pd.api.types.is_numeric_dtype(table[column]):
            columns[column] = np.interp(grid, time, table[column].to_numpy(float))
    return pd.DataFrame(columns)
