"""Every command's --help shows its texts as written: no bracket, colon or emoji code eaten."""

from __future__ import annotations

import re
from typing import Any

import pytest
import typer
from typer.testing import CliRunner

from dpfdi.cli import app

WORD = re.compile(r"[^\s\-]+")


def _commands(group: Any, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    found = [path]
    for name, command in sorted(getattr(group, "commands", {}).items()):
        found += _commands(command, (*path, name))
    return found


def _command(path: tuple[str, ...]) -> Any:
    command = typer.main.get_command(app)
    for name in path:
        command = command.commands[name]  # type: ignore[attr-defined]
    return command


COMMANDS = _commands(typer.main.get_command(app))


def test_every_command_is_checked() -> None:
    names = {" ".join(path) for path in COMMANDS}
    assert {"run", "identify", "diagnose", "simulate", "isolability", "config check"} <= names


@pytest.mark.parametrize("path", COMMANDS, ids=[" ".join(p) or "dpfdi" for p in COMMANDS])
def test_help_renders_every_word_as_written(path: tuple[str, ...]) -> None:
    result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "100"},
                                terminal_width=100)
    assert result.exit_code == 0, result.output
    shown = set(WORD.findall(result.output))
    command = _command(path)
    texts = [command.help or ""] + [
        getattr(parameter, "help", None) or "" for parameter in command.params
    ]
    missing = sorted({word for text in texts for word in WORD.findall(text)} - shown)
    assert missing == [], f"dpfdi {' '.join(path)} --help lost {missing}:\n{result.output}"
    written = "".join(texts)
    invented = sorted({c for c in result.output if ord(c) > 0x2FFF and c not in written})
    assert invented == [], f"characters not in any help text: {invented}"


def test_the_run_help_keeps_the_brackets_and_the_station() -> None:
    output = CliRunner().invoke(app, ["run", "--help"], terminal_width=100).output
    for text in ("[s]", "[vessel]", "[tracking]", "sim:station:"):
        assert text in output
