"""``dpfdi plot``: the figure of a thruster's record in a store (see :mod:`dpfdi.plotting`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from dpfdi.errors import ConfigError

__all__ = ["register"]

console = Console()


def register(app: typer.Typer, user_errors: Callable[[Any], Any]) -> None:
    """Add ``plot`` to ``app``."""

    @app.command("plot")
    @user_errors
    def plot_command(
        db: Annotated[Path, typer.Option(help="SQLite store written by dpfdi run.")],
        out: Annotated[Path, typer.Option(help="PNG file to write.")],
        thruster: Annotated[str | None, typer.Option(
            help="The thruster (source) to draw; needed when the store holds several.")] = None,
        config: Annotated[Path | None, typer.Option(
            help="Configuration file (TOML) of the plant (default: the DP thruster).")] = None,
    ) -> None:
        """Draw a thruster's sensors, test levels and rule matrix from the store's historian."""
        from dpfdi.api import load_config
        from dpfdi.plotting import save_figure, store_figure_data
        from dpfdi.store.sqlite import Store

        if not db.exists():
            raise ConfigError(f"{db}: no such store; run `dpfdi run --db {db}` first")
        plant = load_config(config)
        with Store(db) as store:
            data = store_figure_data(store, plant.system(), thruster,
                                     {i.name: i.unit for i in plant.instruments})
        save_figure(data, out)
        console.print(f"figure of {data.title.removeprefix('dpfdi — ')} written to {out}",
                      highlight=False, soft_wrap=True)
