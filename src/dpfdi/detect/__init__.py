"""Sequential tests on normalised residuals, their calibration and the decorrelation step."""

from __future__ import annotations

from dpfdi.detect.base import SequentialTest, first_alarm
from dpfdi.detect.cusum import MeanCusum, cusum_run_length
from dpfdi.detect.decorrelate import Whitener
from dpfdi.detect.freeze import FreezeTest
from dpfdi.detect.glr import DriftGlr
from dpfdi.detect.range import RangeCheck
from dpfdi.detect.settings import DetectionSettings
from dpfdi.detect.variance import VarianceCusum

__all__ = [
    "DetectionSettings",
    "DriftGlr",
    "FreezeTest",
    "MeanCusum",
    "RangeCheck",
    "SequentialTest",
    "VarianceCusum",
    "Whitener",
    "cusum_run_length",
    "first_alarm",
]
