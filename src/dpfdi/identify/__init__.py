"""Identification of the model functions: filters, least squares, the model file."""

from __future__ import annotations

from dpfdi.filters import GaussianSmoother
from dpfdi.identify.least_squares import LeastSquaresFit, fit_least_squares
from dpfdi.identify.model import IdentifiedModel, PairCalibration, identify

__all__ = [
    "GaussianSmoother",
    "LeastSquaresFit",
    "PairCalibration",
    "IdentifiedModel",
    "fit_least_squares",
    "identify",
]
