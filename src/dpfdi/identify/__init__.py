"""Identification of the model functions: filters, least squares, the model file, and
on-line identification with process-change detection."""

from __future__ import annotations

from dpfdi.filters import GaussianSmoother
from dpfdi.identify.fit import identify
from dpfdi.identify.least_squares import LeastSquaresFit, fit_least_squares
from dpfdi.identify.model import IdentifiedModel, PairCalibration
from dpfdi.identify.online import OnlineIdentifier
from dpfdi.identify.process_change import ProcessChange, ProcessChangeDetector
from dpfdi.identify.recursive import RecursiveLeastSquares

__all__ = [
    "GaussianSmoother",
    "LeastSquaresFit",
    "PairCalibration",
    "IdentifiedModel",
    "OnlineIdentifier",
    "ProcessChange",
    "ProcessChangeDetector",
    "RecursiveLeastSquares",
    "fit_least_squares",
    "identify",
]
