"""Consistency tests on normalised residuals."""

from __future__ import annotations

from dpfdi.detect.tolerance import WindowTest, WindowVerdict, sliding_mean

__all__ = ["WindowTest", "WindowVerdict", "sliding_mean"]
