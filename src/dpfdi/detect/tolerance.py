"""Sliding-window tolerance test on a normalised residual.

The paper's rule "group i equals group j" becomes: over the last ``window``
seconds, the mean of the normalised residual ``z`` is within its tolerance and
its mean square is within the chi-square bound. Both tolerances follow from the
identification — the residual's predicted spread, its correlation time and the
parameter covariance — and a false-alarm probability per evaluation; none is a
hand-set constant in engineering units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import chdtri, ndtri

__all__ = ["WindowTest", "WindowVerdict", "sliding_mean"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def sliding_mean(values: FloatArray, count: int) -> FloatArray:
    """Mean of the last ``count`` values at each sample (NaN until ``count`` are seen).

    >>> sliding_mean(np.arange(5.0), 2)
    array([nan, 0.5, 1.5, 2.5, 3.5])
    """
    x = np.asarray(values, dtype=float)
    total = np.concatenate([[0.0], np.cumsum(x)])
    out = np.full(len(x), np.nan)
    out[count - 1 :] = (total[count:] - total[:-count]) / count
    return out


@dataclass(frozen=True)
class WindowVerdict:
    """Outcome of a window test at every sample.

    ``consistent`` is false where the confirmed test rejects equality; ``ready`` is
    false until a full window of valid samples is available; ``mean_statistic``
    and ``variance_statistic`` are the test statistics divided by their thresholds
    (above 1 means rejection).
    """

    consistent: BoolArray
    ready: BoolArray
    mean_statistic: FloatArray
    variance_statistic: FloatArray


@dataclass(frozen=True)
class WindowTest:
    """Mean and variance test of a normalised residual over a sliding window.

    Parameters
    ----------
    window : float
        Window length [s].
    false_alarm_probability : float
        Probability that either test rejects a fault-free window at one evaluation.
    confirmation : float
        The rejection must persist this long [s] before the entry turns to 0.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> z = rng.standard_normal(2000)
    >>> z[1000:] += 2.0
    >>> verdict = WindowTest().evaluate(z, 10.0, correlation_time=1.0)
    >>> bool(verdict.consistent[:1000].all()), int(np.argmin(verdict.consistent))
    (True, 1034)
    """

    window: float = 10.0
    false_alarm_probability: float = 1e-7
    confirmation: float = 1.0

    def evaluate(
        self,
        normalised: FloatArray,
        sample_rate: float,
        *,
        correlation_time: float,
        bias_variance: FloatArray | None = None,
        valid: BoolArray | None = None,
    ) -> WindowVerdict:
        """Test ``normalised`` (unit variance when consistent) at every sample.

        ``bias_variance`` is the variance, in normalised units, of a constant offset
        the residual may carry because of parameter uncertainty; ``valid`` marks
        usable samples (a window containing any other is not ready).
        """
        z = np.asarray(normalised, dtype=float)
        count = max(int(round(self.window * sample_rate)), 2)
        usable = np.ones(len(z), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        usable &= np.isfinite(z)
        clean = np.where(usable, z, 0.0)
        if len(z) < count:
            empty = np.zeros(len(z))
            return WindowVerdict(np.ones(len(z), bool), np.zeros(len(z), bool), empty, empty)
        ready = sliding_mean(usable.astype(float), count) > 1.0 - 1e-9
        tau = max(correlation_time, 1.0)
        alpha = self.false_alarm_probability / 2.0
        mean = sliding_mean(clean, count)
        mean_variance = np.full(len(z), tau / count)
        if bias_variance is not None:
            bias = np.where(usable, np.asarray(bias_variance, dtype=float), 0.0)
            mean_variance = mean_variance + np.nan_to_num(sliding_mean(bias, count))
        mean_limit = -ndtri(alpha / 2.0) * np.sqrt(mean_variance)
        degrees = max(count / tau, 1.0)
        square_limit = chdtri(degrees, alpha) / degrees
        square = sliding_mean(clean**2, count)
        mean_statistic = np.nan_to_num(np.abs(mean) / mean_limit)
        variance_statistic = np.nan_to_num(square / (square_limit + mean_variance))
        reject = ready & ((mean_statistic > 1.0) | (variance_statistic > 1.0))
        confirmed = _persistent(reject, max(int(round(self.confirmation * sample_rate)), 1))
        return WindowVerdict(~confirmed, ready, mean_statistic, variance_statistic)


def _persistent(flags: BoolArray, count: int) -> BoolArray:
    """True where ``flags`` has been true for the last ``count`` samples."""
    if count <= 1:
        return flags.copy()
    run = sliding_mean(flags.astype(float), count)
    return np.nan_to_num(run) > 1.0 - 1e-9
