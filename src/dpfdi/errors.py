"""Exceptions raised by dpfdi.

Every error a user can cause by handing dpfdi bad input derives from
:class:`DpfdiError`, so the command-line tool can print one clear line and exit
with status 2 instead of a traceback.
"""

from __future__ import annotations

__all__ = ["ConfigError", "DpfdiError", "InputDataError", "ModelFileError"]


class DpfdiError(Exception):
    """Base class of every error caused by the user's input."""


class InputDataError(DpfdiError, ValueError):
    """A data file is malformed.

    Parameters
    ----------
    path : str
        The file that holds the bad data.
    message : str
        What was found and what was expected.
    row : int or None
        The 1-based line number in the file (the header is line 1).
    column : str or None
        The column name.

    Examples
    --------
    >>> str(InputDataError("run.csv", "expected a number, got 'abc'", row=7, column="ia"))
    "run.csv: row 7, column 'ia': expected a number, got 'abc'"
    """

    def __init__(
        self, path: str, message: str, *, row: int | None = None, column: str | None = None
    ) -> None:
        self.path = path
        self.row = row
        self.column = column
        self.message = message
        where = [path]
        location = []
        if row is not None:
            location.append(f"row {row}")
        if column is not None:
            location.append(f"column {column!r}")
        text = where[0] + (": " + ", ".join(location) if location else "")
        super().__init__(f"{text}: {message}")


class ModelFileError(DpfdiError, ValueError):
    """An identified-model file cannot be read or is not a dpfdi model."""


class ConfigError(DpfdiError, ValueError):
    """A configuration value (fault specification, option, configuration file) is invalid."""
