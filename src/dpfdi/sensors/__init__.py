"""Instruments with noise and quantisation, and the sensor faults applied to their readings."""

from __future__ import annotations

from dpfdi.sensors.faults import (
    FAULT_TYPES,
    Bias,
    Drift,
    Fault,
    Gain,
    Precision,
    Stuck,
    parse_fault,
    parse_thruster_faults,
)
from dpfdi.sensors.instruments import COLUMNS, DEFAULT_INSTRUMENTS, Instrument, measure
from dpfdi.sensors.vessel import measure_vessel

__all__ = [
    "COLUMNS",
    "DEFAULT_INSTRUMENTS",
    "FAULT_TYPES",
    "Bias",
    "Drift",
    "Fault",
    "Gain",
    "Instrument",
    "Precision",
    "Stuck",
    "measure",
    "measure_vessel",
    "parse_fault",
    "parse_thruster_faults",
]
