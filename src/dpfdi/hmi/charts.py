"""Trend charts drawn on the server as SVG: no chart library, nothing fetched.

A chart is a few polylines on shared axes with a legend; a gap in the data (NaN) breaks
the line. ISA-101 style: grey axes, one dark line for the main signal, muted ones for its
companions, and colour only for a limit (the threshold of a test at 1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

from markupsafe import Markup

__all__ = ["Line", "line_chart"]

WIDTH, HEIGHT = 760, 220
LEFT, RIGHT, TOP, BOTTOM = 64, 12, 12, 28

#: Drawing order of the styles: the broad twin underneath, the validated value (dashed) on top.
LAYER = {"twin": 0, "main": 1, "validated": 2}


@dataclass(frozen=True)
class Line:
    """One series of a chart; ``style`` is a CSS class of hmi.css (``main``, ``twin``…)."""

    label: str
    times: Sequence[float]
    values: Sequence[float]
    style: str


def _ticks(low: float, high: float, count: int = 5) -> list[float]:
    span = high - low
    if span <= 0:
        return [low]
    raw = span / count
    magnitude = 10 ** math.floor(math.log10(raw))
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw)
    first = math.ceil(low / step) * step
    return [first + k * step for k in range(int((high - first) / step) + 1)]


def line_chart(
    lines: Sequence[Line], *, unit: str = "", limit: float | None = None,
    title: str = "", chart_id: str = "",
) -> Markup:
    """The SVG markup of a chart of ``lines`` (``limit``: a horizontal red line)."""
    points = [(t, v) for line in lines for t, v in zip(line.times, line.values, strict=True)
              if math.isfinite(v)]
    if not points:
        return Markup(f'<p class="empty" id="{escape(chart_id)}">{escape(title)}: '
                      'no data in this window</p>')
    t0 = min(t for t, _ in points)
    t1 = max(max(t for t, _ in points), t0 + 1e-9)
    values = [v for _, v in points] + ([limit] if limit is not None else [])
    v0, v1 = min(values), max(values)
    if v1 - v0 < 1e-12 * max(1.0, abs(v0)):
        v0, v1 = v0 - 1.0, v1 + 1.0
    pad = 0.05 * (v1 - v0)
    v0, v1 = v0 - pad, v1 + pad
    plot_w, plot_h = WIDTH - LEFT - RIGHT, HEIGHT - TOP - BOTTOM

    def x(t: float) -> float:
        return LEFT + (t - t0) / (t1 - t0) * plot_w

    def y(v: float) -> float:
        return TOP + (v1 - v) / (v1 - v0) * plot_h

    parts = [f'<svg class="chart" id="{escape(chart_id)}" viewBox="0 0 {WIDTH} {HEIGHT}" '
             f'role="img" aria-label="{escape(title)}">',
             f'<rect class="plot" x="{LEFT}" y="{TOP}" width="{plot_w}" height="{plot_h}"/>']
    for tick in _ticks(v0, v1):
        parts.append(f'<line class="grid" x1="{LEFT}" x2="{WIDTH - RIGHT}" y1="{y(tick):.1f}" '
                     f'y2="{y(tick):.1f}"/><text class="tick" x="{LEFT - 4}" '
                     f'y="{y(tick) + 4:.1f}" text-anchor="end">{tick:.4g}</text>')
    for tick in _ticks(t0, t1):
        parts.append(f'<text class="tick" x="{x(tick):.1f}" y="{HEIGHT - 10}" '
                     f'text-anchor="middle">{tick:.0f} s</text>')
    if limit is not None:
        parts.append(f'<line class="limit" x1="{LEFT}" x2="{WIDTH - RIGHT}" '
                     f'y1="{y(limit):.1f}" y2="{y(limit):.1f}"/>')
    for line in sorted(lines, key=lambda line: LAYER.get(line.style, 1)):
        segment: list[str] = []
        segments: list[list[str]] = [segment]
        for t, v in zip(line.times, line.values, strict=True):
            if math.isfinite(v):
                segment.append(f"{x(t):.1f},{y(v):.1f}")
            elif segment:
                segment = []
                segments.append(segment)
        for run in segments:
            if run:
                parts.append(f'<polyline class="series {escape(line.style)}" '
                             f'data-label="{escape(line.label)}" points="{" ".join(run)}"/>')
    parts.append("</svg>")
    legend = "".join(f'<span class="key {escape(line.style)}">{escape(line.label)}</span>'
                     for line in lines)
    header = f'<div class="chart-title">{escape(title)} {escape(unit and f"[{unit}]")}</div>'
    return Markup(f'<figure class="trend">{header}{"".join(parts)}'
                  f'<figcaption>{legend}</figcaption></figure>')
