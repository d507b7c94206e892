"""Exceptions raised by dpfdi.

Every error a user can cause by handing dpfdi bad input derives from
:class:`DpfdiError`, so the command-line tool can print one clear line and exit
with status 2 instead of a traceback.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

__all__ = [
    "AlarmError",
    "ConfigError",
    "DpfdiError",
    "InputDataError",
    "ModelFileError",
    "ParameterError",
    "Problems",
    "SessionRefused",
    "StoreError",
    "write_error",
]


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


class ParameterError(DpfdiError, ValueError):
    """A parameter given to a dpfdi object is outside what it accepts.

    The message names the parameter, the value and what was expected, e.g.
    ``VarianceCusum: shift -3: expected a number above 1``.
    """


class AlarmError(DpfdiError, ValueError):
    """An alarm operation is invalid: unknown alarm, wrong state or missing operator."""


class AccessDenied(AlarmError):
    """The operator's role does not allow the action (shelving is an engineer's)."""


class SessionRefused(ConfigError):
    """An OPC UA server or client refuses this configuration.

    The user or password, the security policy, a certificate that is not trusted,
    or a node that does not exist or holds the wrong type: retrying cannot help.
    """


class StoreError(DpfdiError, RuntimeError):
    """The store file cannot be used: not a dpfdi store, too new, or a write was refused."""


class Problems(ValueError):
    """Problems of a configuration found across fields, each at its own location.

    Raised inside the validation of a configuration's table, with locations relative
    to that table (``(("valid_range",), "low 3 must be below high 1")``), and turned
    into one :class:`ConfigError` line naming the file and the field.
    """

    def __init__(self, *items: tuple[tuple[str | int, ...], str]) -> None:
        super().__init__("; ".join(message for _, message in items))
        self.items = items


def write_error(path: str | PathLike[str], error: OSError) -> ConfigError:
    """One line saying why ``path`` cannot be written (a missing folder is named).

    >>> print(write_error("/no/such/out.csv", FileNotFoundError(2, "No such file")))
    /no/such/out.csv: cannot write: the folder /no/such does not exist
    """
    folder = Path(path).parent
    if not folder.is_dir():
        return ConfigError(f"{path}: cannot write: the folder {folder} does not exist")
    return ConfigError(f"{path}: cannot write: {error.strerror or error}")
