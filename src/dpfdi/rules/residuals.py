"""Residuals between pairs of groups: now :mod:`dpfdi.redundancy.residuals`."""

from __future__ import annotations

from dpfdi.redundancy.residuals import normalised_pair, pair_residuals

__all__ = ["normalised_pair", "pair_residuals"]
