"""Rule-base matrix, faulty-group deduction, device isolation and fault identification."""

from __future__ import annotations

from dpfdi.rules.devices import compare_twins, freeze_alarms
from dpfdi.rules.fault_identification import FaultEstimate, identify_fault
from dpfdi.rules.isolate import expected_pattern, faulty_group, is_healthy
from dpfdi.rules.sequential import ResidualVerdict, test_residual

__all__ = [
    "FaultEstimate",
    "ResidualVerdict",
    "compare_twins",
    "expected_pattern",
    "faulty_group",
    "freeze_alarms",
    "identify_fault",
    "is_healthy",
    "test_residual",
]
