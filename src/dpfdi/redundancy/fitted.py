"""What evaluating the groups needs of an identified model.

:class:`~dpfdi.identify.model.IdentifiedModel` is one such model; the redundancy
layer reads these attributes only, so it does not depend on identification.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dpfdi.filters import GaussianSmoother

__all__ = ["FittedModel"]


class FittedModel(Protocol):
    """The parameters of every function, their covariance, the instruments' noise and
    the filter the functions were identified with."""

    @property
    def theta(self) -> NDArray[np.float64]:
        """The parameters of every function, in the system's order."""
        ...

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Their covariance (10)."""
        ...

    @property
    def noise(self) -> Mapping[str, float]:
        """Standard deviation of each instrument's noise."""
        ...

    @property
    def smoother(self) -> GaussianSmoother:
        """The filter of the functions' regressors."""
        ...
