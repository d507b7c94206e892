"""Progress of long work: a bar on a terminal, a line every few seconds elsewhere.

Both say how many samples of how many are done, how fast and how long is left; a
run whose length is unknown says how many so far. On a terminal the bar is rich's
and disappears at the end, so the final summary stands on its own line; elsewhere
(a log, a pipe) a plain line goes to standard error every ``interval`` seconds and
the summary on standard output is not mixed with them.
"""

from __future__ import annotations

import time as clock
from collections.abc import Callable

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["RunProgress"]


class RunProgress:
    """Report ``update(count, time)`` calls of a run of ``total`` samples (``None``: unknown).

    Examples
    --------
    >>> import io
    >>> ticks = iter([0.0, 1.0, 6.0, 12.0])
    >>> out = io.StringIO()
    >>> progress = RunProgress(1000, Console(file=out, width=80), interval=5.0,
    ...                        terminal=False, now=lambda: next(ticks))
    >>> progress.update(100, 10.0)   # 1 s in: too soon for a line
    >>> progress.update(400, 40.0)   # 6 s in
    >>> progress.update(500, 50.0)   # 12 s in
    >>> progress.close()
    >>> print(out.getvalue().strip())
    400/1000 samples (40 %), t = 40 s, 67 samples/s, about 9 s left
    500/1000 samples (50 %), t = 50 s, 42 samples/s, about 12 s left
    """

    def __init__(
        self, total: int | None, console: Console, *, interval: float = 5.0,
        terminal: bool | None = None, now: Callable[[], float] = clock.monotonic,
    ) -> None:
        self.total = total
        self.console = console
        self.interval = float(interval)
        self.terminal = console.is_terminal if terminal is None else terminal
        self._now = now
        self._started = now()
        self._last_line = self._started
        self._bar: Progress | None = None
        self._task = None
        if self.terminal:
            self._bar = Progress(
                TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("samples"), TimeElapsedColumn(), TextColumn("left"),
                TimeRemainingColumn(), console=console, transient=True,
            )
            self._task = self._bar.add_task("run", total=total)
            self._bar.start()

    def update(self, count: int, time: float) -> None:
        """``count`` samples done, the last at stream time ``time`` [s]."""
        if self._bar is not None and self._task is not None:
            self._bar.update(self._task, completed=count, description=f"t = {time:.0f} s")
            return
        now = self._now()
        if now - self._last_line < self.interval:
            return
        self._last_line = now
        rate = count / max(now - self._started, 1e-9)
        if self.total:
            share = f"{count}/{self.total} samples ({100 * count / self.total:.0f} %)"
            left = max(self.total - count, 0) / max(rate, 1e-9)
            tail = f", about {left:.0f} s left"
        else:
            share, tail = f"{count} samples", ""
        self.console.print(f"{share}, t = {time:.0f} s, {rate:.0f} samples/s{tail}",
                           highlight=False, soft_wrap=True)

    def close(self) -> None:
        """End the report (the bar disappears)."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
