"""Functional (model) and physical (twin) redundancy of a system's instruments."""

from __future__ import annotations

from dpfdi.redundancy.functions import PARAMETER_NAMES, ThrusterActive, ThrusterReactive
from dpfdi.redundancy.groups import GroupOutputs, evaluate_groups
from dpfdi.redundancy.model_function import ModelFunction
from dpfdi.redundancy.system import Group, System

__all__ = [
    "PARAMETER_NAMES",
    "Group",
    "GroupOutputs",
    "ModelFunction",
    "System",
    "ThrusterActive",
    "ThrusterReactive",
    "evaluate_groups",
]
