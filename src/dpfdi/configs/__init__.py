"""The configurations shipped with dpfdi (TOML files next to this module)."""

from __future__ import annotations

__all__ = ["EXAMPLES"]

#: Names of the shipped configurations, ``NAME.toml``; the first is the default.
EXAMPLES = ("thruster", "pump")
