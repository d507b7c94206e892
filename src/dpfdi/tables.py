"""The store's events and alarms as tables that fit an 80-column terminal.

Every column but the last has the width of its longest cell and never wraps; the
last one — the message — takes the rest of the line unwrapped (for alarms, a line
of its own under the alarm), so a message is one line to read, copy or grep,
however narrow the terminal (which folds a long one itself). Narrow tables show
the time of day of the wall clock (the date goes in the title), short state names
explained under the table, and the source joined to the sensor (``T2.n``), or left
out when it is the same on every row (a single system); ``wide`` shows full ISO
8601 wall-clock times, full state names and every column.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from rich.console import Console
from rich.text import Text

__all__ = ["SHORT_STATES", "alarm_rows", "event_rows", "print_rows"]

#: Short names of the ISA-18.2 alarm states, for narrow tables.
SHORT_STATES = {
    "normal": "normal",
    "active-unacknowledged": "unack",
    "active-acknowledged": "acked",
    "returned-unacknowledged": "rtn-unack",
    "shelved": "shelved",
    "suppressed": "suppressed",
    "out-of-service": "oos",
}


def print_rows(
    console: Console, title: str, headers: Sequence[str], rows: Sequence[Sequence[str]],
    notes: Sequence[str] = (), below: bool = False,
) -> None:
    """A title, the header and the rows in columns, then the notes.

    ``below``: the last column goes on a line of its own under each row, indented; the
    further lines of a last cell (an alarm's comments) always do.

    >>> console = Console(width=40, color_system=None)
    >>> print_rows(console, "Alarms", ["id", "message"], [["1", "ia_r: bias +200 A"]])
    Alarms
    id  message
    1   ia_r: bias +200 A
    """
    widths = [max([len(h)] + [len(r[k]) for r in rows]) for k, h in enumerate(headers[:-1])]

    def line(cells: Sequence[str]) -> str:
        fixed = "  ".join(cell.ljust(width) for cell, width in zip(cells, widths, strict=False))
        if below:
            return fixed
        return f"{fixed}  {cells[-1]}" if widths else cells[-1]

    console.print(Text(title, style="bold"), soft_wrap=True)
    console.print(Text(line(headers).rstrip(), style="bold"), soft_wrap=True)
    for row in rows:
        last, *further = row[-1].split("\n")
        console.print(Text(line([*row[:-1], last]).rstrip()), soft_wrap=True)
        for text in [last, *further] if below else further:
            console.print(Text(f"    {text}"), soft_wrap=True)
    for note in notes:
        console.print(Text(note, style="dim"), soft_wrap=True)


def _shelf(alarm: Any) -> str:
    """How long a shelved alarm stays hidden."""
    end = "" if alarm.shelved_until is None else f"t = {alarm.shelved_until:.1f} s"
    if alarm.shelved_until_clear:
        return "shelved until its condition clears" + (f", at the latest {end}" if end else "")
    return f"shelved until {end}" if end else "shelved"


def _clock(wall_time: str | None, wide: bool) -> str:
    """``HH:MM:SS`` of an ISO 8601 time (all of it when ``wide``), ``-`` if unknown."""
    if not wall_time:
        return "-"
    return wall_time if wide else wall_time[11:19]


def _dates(times: Sequence[str | None]) -> str:
    days = sorted({t[:10] for t in times if t})
    if not days:
        return ""
    return f"; wall clock UTC {days[0]}" + (f" to {days[-1]}" if len(days) > 1 else "")


def _fold_source(
    headers: list[str], rows: list[list[str]], wide: bool, several: bool | None
) -> tuple[list[str], list[list[str]]]:
    """Narrow tables: the source joins the sensor as ``T2.n`` (as ``--fault`` names it), and
    disappears for a single system (``several``: the store names several sources; ``None``:
    the rows tell)."""
    k, j = headers.index("source"), headers.index("sensor")
    if wide:
        return headers, rows
    if several or (several is None and len({row[k] for row in rows}) > 1):
        for row in rows:
            row[j] = f"{row[k]}.{row[j]}" if row[j] else row[k]
    return headers[:k] + headers[k + 1:], [row[:k] + row[k + 1:] for row in rows]


def event_rows(
    records: Sequence[Any], wide: bool, several: bool | None = None
) -> tuple[str, list[str], list[list[str]]]:
    """Title suffix, headers and rows of the events table."""
    headers = ["time [s]", "UTC" if not wide else "wall clock (UTC)", "kind", "source",
               "sensor", "message"]
    rows = [[f"{r.time:.1f}", _clock(r.wall_time, wide), r.kind, r.source, r.sensor or "",
             r.message] for r in records]
    headers, rows = _fold_source(headers, rows, wide, several)
    suffix = "" if wide else _dates([r.wall_time for r in records])
    return suffix, headers, rows


def alarm_rows(
    alarms: Sequence[Any], wide: bool, several: bool | None = None,
    comments: Mapping[int, Sequence[Any]] | None = None,
) -> tuple[str, list[str], list[list[str]], list[str]]:
    """Title suffix, headers, rows and the legend of the short state names.

    ``comments``: each alarm's comments (by alarm id), a line each under its message.
    """
    headers = ["id", "priority", "state", "source", "sensor", "raised [s]", "acknowledged",
               "message"]
    rows = []
    for a in alarms:
        state = a.state.value if wide else SHORT_STATES.get(a.state.value, a.state.value)
        acknowledged = ""
        if a.acknowledged_by:
            acknowledged = f"{a.acknowledged_by} {_clock(a.acknowledged_wall_time, wide)}"
            if wide and a.acknowledged_at is not None:
                acknowledged += f" (t = {a.acknowledged_at:.1f} s)"
        raised = "" if a.raised_at is None else f"{a.raised_at:.1f}"
        remarks = [f"comment {_clock(c.wall_time, wide)} {c.operator}: {c.text}"
                 for c in (comments or {}).get(a.id, ())]
        if a.state.value == "shelved":
            remarks.insert(0, _shelf(a))
        rows.append([str(a.id), a.priority.value, state, a.source, a.sensor or "", raised,
                     acknowledged, "\n".join([a.message, *remarks])])
    headers, rows = _fold_source(headers, rows, wide, several)
    legend = []
    if not wide:
        used = [s.state.value for s in alarms]
        legend = [f"{short} = {full}" for full, short in SHORT_STATES.items()
                  if full in used and short != full]
    notes = [f"states: {', '.join(legend)}"] if legend else []
    stamps = [c.wall_time for a in alarms for c in (comments or {}).get(a.id, ())]
    suffix = "" if wide else _dates([*(a.acknowledged_wall_time for a in alarms), *stamps])
    return suffix, headers, rows, notes
