"""Rule-base matrix, faulty-group deduction and device isolation."""

from __future__ import annotations

from dpfdi.rules.devices import TwinComparison, compare_twins
from dpfdi.rules.isolate import expected_pattern, faulty_group, is_healthy
from dpfdi.rules.matrix import MatrixTrace, consistency_matrices

__all__ = [
    "MatrixTrace",
    "TwinComparison",
    "compare_twins",
    "consistency_matrices",
    "expected_pattern",
    "faulty_group",
    "is_healthy",
]
