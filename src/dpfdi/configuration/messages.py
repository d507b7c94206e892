"""One line per configuration error: ``FILE: FIELD: problem``.

pydantic reports every problem of a file with its location as a tuple; an engineer
editing the file wants the first one, written as the field looks in the file
(``groups[3].sensors.voltage``: entries of arrays counted from 1, as an engineer counts
the ``[[groups]]`` in the file), what was wrong and what would be right — the first few
problems spelled out, how many more counted. TOML syntax errors name the line and column instead.
"""

from __future__ import annotations

import re
import tomllib
import types
import typing
from typing import Any

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from dpfdi.configuration.sections import Location, Problems

__all__ = ["field_path", "toml_message", "validation_message"]


def field_path(location: Location) -> str:
    """The field as it looks in the file, entries of arrays counted from 1.

    >>> field_path(("groups", 2, "sensors", "voltage"))  # the third [[groups]]
    'groups[3].sensors.voltage'
    >>> field_path(())
    '(top level)'
    """
    text = ""
    for part in location:
        text += f"[{part + 1}]" if isinstance(part, int) else f".{part}" if text else str(part)
    return text or "(top level)"


def _model_at(root: type[BaseModel], location: Location) -> type[BaseModel] | None:
    """The table model at ``location`` below ``root``, if any."""
    current: Any = root
    for part in location:
        if isinstance(current, type) and issubclass(current, BaseModel):
            fields = {info.alias or name: info for name, info in current.model_fields.items()}
            if part not in fields:
                return None
            current = fields[str(part)].annotation
        else:  # an item of a list, or a value of a dictionary
            arguments = typing.get_args(current)
            current = arguments[-1] if arguments else None
        while typing.get_origin(current) in (typing.Union, types.UnionType):
            current = next(a for a in typing.get_args(current) if a is not type(None))
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _describe(error: ErrorDetails, root: type[BaseModel]) -> list[str]:
    """One ``FIELD: message`` line per problem in one pydantic error."""
    location: Location = tuple(error["loc"])
    cause = error.get("ctx", {}).get("error")
    if isinstance(cause, Problems):
        return [f"{field_path(location + where)}: {message}" for where, message in cause.items]
    kind = error["type"]
    where = field_path(location)
    if kind == "extra_forbidden":
        model = _model_at(root, location[:-1])
        allowed = [info.alias or name for name, info in model.model_fields.items()] if model else []
        hint = f"; the allowed fields are {', '.join(allowed)}" if allowed else ""
        return [f"{where}: unknown field {location[-1]!r}{hint}"]
    if kind == "missing":
        if len(location) == 1 and _model_at(root, location) is not None:
            return [f"{where}: missing the [{location[0]}] table"]
        return [f"{where}: required field is missing"]
    message = error["msg"].removeprefix("Value error, ")
    value = error.get("input")
    got = "" if isinstance(value, dict) else f", got {value!r}"
    return [f"{where}: {message[:1].lower()}{message[1:]}{got}"]


#: Problems of a file spelled out in its one line; more are counted.
SHOWN_PROBLEMS = 3


def validation_message(error: ValidationError, root: type[BaseModel], source: str) -> str:
    """The first problems as one line (``; `` between them), and how many more there are."""
    lines = [line for detail in error.errors() for line in _describe(detail, root)]
    shown = "; ".join(lines[:SHOWN_PROBLEMS])
    hidden = len(lines) - SHOWN_PROBLEMS
    more = f" (and {hidden} more problem{'s' if hidden > 1 else ''})" if hidden > 0 else ""
    return f"{source}: {shown}{more}"


def toml_message(error: tomllib.TOMLDecodeError, source: str) -> str:
    """A TOML syntax error as one line naming its line and column.

    >>> try:
    ...     tomllib.loads("name = \\n")
    ... except tomllib.TOMLDecodeError as error:
    ...     print(toml_message(error, "plant.toml"))
    plant.toml: line 1, column 8: invalid TOML: Invalid value
    """
    message = str(error)
    found = re.search(r" \(at (line \d+, column \d+|end of document)\)$", message)
    if found is None:
        return f"{source}: invalid TOML: {message}"
    where = found.group(1).replace("end of document", "end of file")
    return f"{source}: {where}: invalid TOML: {message[: found.start()]}"
