"""Command-line commands of the alarm list: alarms, ack, comment, shelve, unshelve.

Each action is written to the store at once (:mod:`dpfdi.application.commands`), so
``dpfdi alarms``, the operator station and the OPC UA conditions show it; a running
supervisor applies it at its next commit. Registered on the main application by
:func:`register`.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from dpfdi.errors import ConfigError

__all__ = ["register"]

console = Console()

_ALARM_ID = typer.Argument(help="Alarm id (see dpfdi alarms).")


def register(app: typer.Typer, user_errors: Callable[[Any], Any]) -> None:
    """Add the alarm list's commands to ``app``."""

    @app.command("alarms")
    @user_errors
    def alarms_command(
        db: Annotated[Path, typer.Option(help="SQLite store.")],
        all_alarms: Annotated[bool, typer.Option("--all", help="Include normal ones.")] = False,
        as_json: Annotated[bool, typer.Option("--json", help="One JSON object per line.")] = False,
        wide: Annotated[bool, typer.Option(
            help="Full state names, wall-clock times and every column.")] = False,
    ) -> None:
        """List the alarms that need the operator (all of them with --all), with comments.

        With no supervisor running, shelves whose time is over end first (wall clock).
        """
        from dpfdi.application.commands import expire_idle_shelves, supervisor_running
        from dpfdi.store.sqlite import Store

        with Store(_existing(db)) as store:
            if not supervisor_running(store):
                expire_idle_shelves(store)
            alarms = store.alarms(standing_only=not all_alarms)
            comments: dict[int, list[Any]] = {}
            for comment in store.comments():
                comments.setdefault(comment.alarm_id, []).append(comment)
            several = len(store.sources()) > 1
        if as_json:
            for alarm in alarms:
                kept = [_comment(c) for c in comments.get(alarm.id, [])]
                sys.stdout.write(json.dumps({**alarm.to_dict(), "comments": kept}) + "\n")
            return
        from dpfdi.tables import alarm_rows, print_rows

        suffix, headers, rows, notes = alarm_rows(alarms, wide, several, comments)
        print_rows(console, f"Alarms in {db}{suffix}", headers, rows, notes, below=not wide)

    @app.command("ack")
    @user_errors
    def ack_command(
        alarm_id: Annotated[int, _ALARM_ID],
        operator: Annotated[str, typer.Option(help="Your name.")],
        db: Annotated[Path, typer.Option(help="SQLite store.")],
        comment: Annotated[str, typer.Option(help="Note kept with the acknowledgment.")] = "",
    ) -> None:
        """Acknowledge an alarm (after repair, for a sensor fault)."""
        from dpfdi.application.acknowledge import acknowledge

        message = acknowledge(_existing(db), alarm_id, operator, comment)
        console.print(message, soft_wrap=True)

    @app.command("comment")
    @user_errors
    def comment_command(
        alarm_id: Annotated[int, _ALARM_ID],
        text: Annotated[str, typer.Option(help="The comment.")],
        operator: Annotated[str, typer.Option(help="Your name.")],
        db: Annotated[Path, typer.Option(help="SQLite store.")],
    ) -> None:
        """Add a comment to an alarm's record (its state does not change)."""
        from dpfdi.application.commands import record_comment
        from dpfdi.store.sqlite import Store

        with Store(_existing(db)) as store:
            comment = record_comment(store, alarm_id, operator, text)
        console.print(f"alarm {alarm_id}: comment by {comment.operator} at {comment.wall_time} "
                      "kept", soft_wrap=True, highlight=False)

    @app.command("shelve")
    @user_errors
    def shelve_command(
        alarm_id: Annotated[int, _ALARM_ID],
        operator: Annotated[str, typer.Option(help="Your name.")],
        db: Annotated[Path, typer.Option(help="SQLite store.")],
        minutes: Annotated[float | None, typer.Option(
            help="How long, at most 720 (a watch).")] = None,
        until_clear: Annotated[bool, typer.Option(
            "--until-clear", help="One-shot: until the alarm's condition clears.")] = False,
        comment: Annotated[str, typer.Option(help="Why (kept with the shelf).")] = "",
    ) -> None:
        """Shelve a nuisance alarm: hidden for --minutes, or --until-clear (one-shot: until
        its condition clears), or until dpfdi unshelve."""
        from dpfdi.application.commands import LONGEST_SHELF

        if (minutes is None) == (not until_clear):
            raise ConfigError("shelve: give either --minutes N or --until-clear"
                              + (", not both" if until_clear else ""))
        if until_clear:
            _act(db, "shelve-until-clear", alarm_id, operator, comment, None)
            console.print(f"alarm {alarm_id} shelved by {operator} until its condition clears",
                          soft_wrap=True, highlight=False)
            return
        assert minutes is not None
        if not (math.isfinite(minutes) and 0 < minutes * 60.0 <= LONGEST_SHELF):
            raise ConfigError(f"--minutes {minutes:g}: expected more than 0 and at most "
                              f"{LONGEST_SHELF / 60.0:g}")
        until = _act(db, "shelve", alarm_id, operator, comment, minutes * 60.0).shelved_until
        console.print(f"alarm {alarm_id} shelved by {operator} for {minutes:g} min "
                      f"(until t = {until:.1f} s)", soft_wrap=True, highlight=False)

    @app.command("unshelve")
    @user_errors
    def unshelve_command(
        alarm_id: Annotated[int, _ALARM_ID],
        operator: Annotated[str, typer.Option(help="Your name.")],
        db: Annotated[Path, typer.Option(help="SQLite store.")],
        comment: Annotated[str, typer.Option(help="Note kept with the action.")] = "",
    ) -> None:
        """End an alarm's shelf now."""
        alarm = _act(db, "unshelve", alarm_id, operator, comment, None)
        console.print(f"alarm {alarm_id} unshelved by {operator}: {alarm.state.value}",
                      soft_wrap=True, highlight=False)


def _act(db: Path, action: str, alarm_id: int, operator: str, comment: str,
         duration: float | None) -> Any:
    """Record ``action`` on one alarm in the store; the alarm as recorded."""
    from dpfdi.application.commands import record_action, supervisor_running
    from dpfdi.store.sqlite import Store

    with Store(_existing(db)) as store:
        record_action(store, action, [alarm_id], operator, comment=comment.strip(),
                      duration=duration, live=supervisor_running(store))
        return store.alarm(alarm_id)


def _comment(comment: Any) -> dict[str, Any]:
    """A comment as ``dpfdi alarms --json`` shows it."""
    return {name: value for name, value in comment.to_dict().items()
            if name not in ("id", "alarm_id", "dedupe_key")}


def _existing(db: Path) -> Path:
    if not db.exists():
        raise ConfigError(f"{db}: no such store; run `dpfdi run --db {db}` first")
    return db
