"""Long work shows its progress with a total and the time left; the summary stands alone."""

from __future__ import annotations

import io
from pathlib import Path

from rich.console import Console
from typer.testing import CliRunner

from dpfdi.cli import app
from dpfdi.cli_supervisor import _total_samples
from dpfdi.progress import RunProgress


def test_a_line_every_few_seconds_with_the_total_and_the_time_left() -> None:
    ticks = iter([0.0, 2.0, 5.0, 7.0, 10.5])
    out = io.StringIO()
    progress = RunProgress(600, Console(file=out, width=80), interval=5.0, terminal=False,
                           now=lambda: next(ticks))
    for count in (100, 200, 300, 400):
        progress.update(count, count / 10.0)
    progress.close()
    assert out.getvalue().splitlines() == [
        "200/600 samples (33 %), t = 20 s, 40 samples/s, about 10 s left",
        "400/600 samples (67 %), t = 40 s, 38 samples/s, about 5 s left",
    ]


def test_on_a_terminal_a_bar_with_the_total_that_leaves_no_trace() -> None:
    out = io.StringIO()
    console = Console(file=out, width=80, force_terminal=True)
    progress = RunProgress(3000, console)
    progress.update(1500, 150.0)
    progress.close()
    console.print("summary")
    text = out.getvalue()
    assert "/3000" in text and "left" in text
    assert text.rstrip().endswith("summary")


def test_the_total_of_a_recording_and_of_a_simulation(tmp_path: Path) -> None:
    csv = tmp_path / "x.csv"
    runner = CliRunner()
    assert runner.invoke(app, ["simulate", "--out", str(csv), "--duration", "12"]).exit_code == 0
    assert _total_samples(f"csv:{csv}", 0.0) == 120
    assert _total_samples("sim:step", 30.0) == 300
    assert _total_samples(f"csv:{tmp_path / 'absent.csv'}", 0.0) is None


def test_the_run_summary_is_its_own_line(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["run", "--source", "sim:step", "--duration", "20",
                                      "--db", str(tmp_path / "x.db")])
    assert result.exit_code == 0
    assert result.stdout.splitlines() == [
        "200 samples (resumed after 0), 1 event, 0 rejected samples, 0 data warnings; "
        f"store {tmp_path / 'x.db'}"]
