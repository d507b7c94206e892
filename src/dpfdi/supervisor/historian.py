"""What the 1 Hz historian keeps besides the validated signals: readings and test levels.

The operator's trends show an instrument against its twin and its validated value, and
how close each consistency test is to alarming. Beside the validated signals the
historian therefore keeps, for each thruster, every instrument's raw reading
(variable ``sensor:NAME``, origin ``instrument``) and every residual test's statistic
as a fraction of its threshold (variable ``test:KIND:PAIR:TEST``, origin ``test``,
quality ``alarm`` once the residual has alarmed), with the thruster as the source.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["SENSOR_PREFIX", "TEST_PREFIX", "historian_rows"]

#: Variable prefix of an instrument's raw reading in the historian.
SENSOR_PREFIX = "sensor:"

#: Variable prefix of a residual test's statistic over its threshold.
TEST_PREFIX = "test:"


def historian_rows(supervisor: Any) -> list[tuple[Any, ...]]:
    """Rows ``(time, source, variable, value, quality, origin)`` of the last sample.

    ``supervisor`` is a :class:`~dpfdi.supervisor.scheduler.Supervisor` or a
    :class:`~dpfdi.supervisor.fleet.Fleet` (each thruster under its own name).
    """
    members = getattr(supervisor, "supervisors", None)
    if members is not None:
        return [row for member in members.values() for row in historian_rows(member)]
    if not supervisor.history:
        return []
    time, values = supervisor.history[-1]
    if time != supervisor.last_time:
        return []
    source = supervisor.options.source
    rows: list[tuple[Any, ...]] = [
        (time, source, SENSOR_PREFIX + column, value if math.isfinite(value) else None,
         "raw", "instrument")
        for column, value in zip(supervisor.columns, values, strict=True)
    ]
    monitor = supervisor.monitor
    if monitor is None:
        return rows
    for name, alarmed, ratios in monitor.levels():
        quality = "alarm" if alarmed else "good"
        for test, ratio in ratios.items():
            variable = _VARIABLES.get((name, test))
            if variable is None:
                variable = _VARIABLES[name, test] = f"{TEST_PREFIX}{name}:{test}"
            value = float(ratio) if math.isfinite(ratio) else None
            rows.append((time, source, variable, value, quality, "test"))
    return rows


#: Each test level's variable name, made once.
_VARIABLES: dict[tuple[str, str], str] = {}
