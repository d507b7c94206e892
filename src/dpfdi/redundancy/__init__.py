"""Functional (model) and physical (twin) redundancy of the thruster's instruments."""

from __future__ import annotations

from dpfdi.redundancy.functions import PARAMETER_NAMES, active_power, reactive_power
from dpfdi.redundancy.groups import (
    DEFAULT_GROUPS,
    DEFAULT_TWINS,
    Group,
    GroupOutputs,
    evaluate_groups,
)

__all__ = [
    "DEFAULT_GROUPS",
    "DEFAULT_TWINS",
    "PARAMETER_NAMES",
    "Group",
    "GroupOutputs",
    "active_power",
    "evaluate_groups",
    "reactive_power",
]
