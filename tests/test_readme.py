"""Every console example of the README, run in order in one scratch folder.

Each ``$ `` line (with its ``\\`` continuations) is a command; the lines under it are
what it prints. A command must succeed (exit status 0; 2 when the README shows an
``error:`` line), and the lines shown must be what it printed, one for one — a line
``...`` stands for any number of lines, ``...`` inside a line for any text, and
wall-clock times and dates match any such time. ``dpfdi`` commands run in this
process through the command-line application (the same code as the script);
anything else (``sed``) runs in a shell. Commands that serve until stopped or ask
for a password (``dpfdi hmi``, ``dpfdi hmi-user``, ``run --hmi``) are only parsed:
their options must exist and take the values shown.
"""

from __future__ import annotations

import re
import shlex
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from dpfdi.cli import app

README = Path(__file__).resolve().parents[1] / "README.md"

#: Commands that do not end by themselves or need a terminal: parsed, not run.
SERVING = re.compile(r"^dpfdi (hmi|hmi-user)\b|--hmi\b")

_CLOCKS = [
    (re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z"), "<UTC>"),
    (re.compile(r"\d{4}-\d\d-\d\d"), "<DATE>"),
    (re.compile(r"\b\d\d:\d\d:\d\d\b"), "<TIME>"),
]


@dataclass
class Example:
    """One command of the README and the lines it shows under it."""

    line: int
    command: str
    shown: list[str] = field(default_factory=list)


def examples(text: str) -> list[Example]:
    """The commands of every ``console`` block, in order."""
    found: list[Example] = []
    inside = False
    continued = False
    for number, line in enumerate(text.splitlines(), start=1):
        if line.startswith("```"):
            inside = line.strip() == "```console"
            continued = False
            continue
        if not inside:
            continue
        if continued:
            found[-1].command += " " + line.strip().removesuffix("\\").strip()
            continued = line.rstrip().endswith("\\")
        elif line.startswith("$ "):
            command = line[2:].strip()
            continued = command.endswith("\\")
            found.append(Example(number, command.removesuffix("\\").strip()))
        elif found:
            found[-1].shown.append(line)
    return found


def _normal(line: str) -> str:
    for pattern, mark in _CLOCKS:
        line = pattern.sub(mark, line)
    return " ".join(line.split())


def _matches(shown: str, printed: str) -> bool:
    pieces = [re.escape(piece) for piece in _normal(shown).split("...")]
    return re.fullmatch(".*".join(pieces), _normal(printed)) is not None


def check_output(example: Example, printed: list[str]) -> None:
    """The shown lines are the printed ones, one for one (``...`` lines skip any)."""
    position = 0
    skipping = False
    for shown in example.shown:
        if shown.strip() == "...":
            skipping = True
            continue
        while position < len(printed) and not _matches(shown, printed[position]):
            if not skipping:
                break
            position += 1
        assert position < len(printed) and _matches(shown, printed[position]), (
            f"README line {example.line}: `{example.command}` does not print\n  {shown}\n"
            f"it printed:\n" + "\n".join(printed))
        position += 1
        skipping = False


def _parse_only(arguments: list[str]) -> None:
    command = typer.main.get_command(app)
    assert isinstance(command, typer.core.TyperGroup)
    name, *rest = arguments
    sub = command.commands.get(name)
    assert sub is not None, f"no command {name!r}"
    sub.make_context(name, rest)


def run_example(example: Example, runner: CliRunner, folder: Path) -> None:
    """Run one command (each part of an ``&&`` chain) and check what it printed."""
    expected = 2 if any(line.startswith("error:") for line in example.shown) else 0
    printed: list[str] = []
    for part in example.command.split(" && "):
        words = shlex.split(part, comments=True)
        if words and words[0] == "dpfdi" and SERVING.search(part):
            _parse_only(words[1:])
            continue
        if words and words[0] == "dpfdi":
            result = runner.invoke(app, words[1:])
            if result.exception is not None and not isinstance(result.exception, SystemExit):
                raise result.exception
            code = result.exit_code
            output = result.stdout + (result.stderr if code else "")
        else:
            done = subprocess.run(part, shell=True, cwd=folder, capture_output=True, text=True,
                                  timeout=1200, check=False)
            code, output = done.returncode, done.stdout + done.stderr
        assert code == expected, (
            f"README line {example.line}: `{part}` ended with status {code}:\n{output}")
        printed += output.splitlines()
    check_output(example, printed)


def test_the_readme_has_runnable_examples() -> None:
    found = examples(README.read_text(encoding="utf-8"))
    commands = [e.command for e in found]
    assert len(found) > 20
    assert any(c.startswith("dpfdi diagnose") and "--plot" in c for c in commands)
    assert any(c.startswith("dpfdi run") and "--vessel" in c for c in commands)


def test_every_console_example_of_the_readme_runs_in_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COLUMNS", "80")
    runner = CliRunner()
    for example in examples(README.read_text(encoding="utf-8")):
        run_example(example, runner, tmp_path)


def test_a_line_the_command_does_not_print_is_caught() -> None:
    example = Example(1, "dpfdi --version", ["dpfdi 9.9.9"])
    with pytest.raises(AssertionError, match="does not print"):
        check_output(example, ["dpfdi 0.1.0"])
    check_output(Example(1, "x", ["a ... c", "...", "z"]), ["a b c", "d", "e", "z"])
    with pytest.raises(AssertionError):
        check_output(Example(1, "x", ["a", "z"]), ["a", "b", "z"])
    assert _matches("120.1  07:13:35  state", "120.1     09:00:01  state")
