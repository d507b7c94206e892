"""Least-squares pieces of the identification: fitting with priors, noise, correlation time."""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from dpfdi.errors import InputDataError
from dpfdi.identify.least_squares import LeastSquaresFit, fit_least_squares
from dpfdi.redundancy.system import System

__all__ = ["fit_with_priors", "instrument_noise", "integrated_correlation_time", "twin_noise"]

FloatArray = NDArray[np.float64]


def fit_with_priors(
    regressors: FloatArray, target: FloatArray, instruments: FloatArray | None,
    system: System, lags: int, source: str,
) -> LeastSquaresFit:
    """Least squares; a parameter the data do not excite is tied to its prior ratio to
    another (``system.priors``), else the identification is refused."""
    names = list(system.parameter_names)
    scale = np.linalg.norm(regressors, axis=0)
    tied = {
        name: system.priors[name] for k, name in enumerate(names)
        if name in system.priors and scale[k] <= 1e-9 * max(float(scale.max()), 1e-300)
    }
    for attempt in range(2):
        free = [n for n in names if n not in tied]
        mapping = np.zeros((len(names), len(free)))
        for k, name in enumerate(names):
            if name in tied:
                base, ratio = tied[name]
                mapping[k, free.index(base)] = ratio
            else:
                mapping[k, free.index(name)] = 1.0
        try:
            fit = fit_least_squares(
                regressors @ mapping, target,
                None if instruments is None else instruments @ mapping, correlation_lags=lags,
            )
        except (ValueError, np.linalg.LinAlgError) as error:
            raise InputDataError(source, f"cannot identify: {error}") from None
        variances = np.diag(fit.covariance)
        # A variance at or below zero is the rounding of an undetermined parameter.
        errors = np.sqrt(np.where(variances > 0.0, variances, np.inf))
        loose = [n for n, v, e in zip(free, fit.theta, errors, strict=True) if not e < abs(v)]
        if not loose:
            theta = mapping @ fit.theta
            covariance = mapping @ fit.covariance @ mapping.T
            return LeastSquaresFit(theta, covariance, fit.residual_variance, fit.samples)
        untied = [n for n in loose if n not in system.priors]
        if untied or attempt:
            undetermined = untied or loose
            listed = ", ".join(
                f"{n} = {fit.theta[free.index(n)]:.4g} ± {errors[free.index(n)]:.2g}"
                for n in undetermined)
            functions = dict.fromkeys(n.partition(".")[0] for n in undetermined)
            hints = [system.excitation.get(f) or f"record fault-free data that move the "
                     f"inputs of {f} over their range" for f in functions]
            verb = "is" if len(undetermined) == 1 else "are"
            raise InputDataError(
                source, f"the data do not excite the model: {listed} {verb} undetermined; "
                f"{'; '.join(hints)}",
            )
        tied.update({n: system.priors[n] for n in loose})
    raise AssertionError("unreachable")  # pragma: no cover


def twin_noise(table: pd.DataFrame, system: System) -> dict[str, float]:
    """Each twinned instrument's noise: half the variance of its difference with its twin.

    Two instruments of one variable cannot tell whose noise is whose, so each
    gets half the variance of their difference.
    """
    noise: dict[str, float] = {}
    for device in system.instruments:
        twin = system.twins.get(device)
        if twin is not None and twin in table.columns:
            difference = table[device].to_numpy(float) - table[twin].to_numpy(float)
            noise[device] = float(np.std(difference) / np.sqrt(2.0))
    return noise


def instrument_noise(
    table: pd.DataFrame, system: System, source: str, estimates: dict[str, float] | None = None
) -> dict[str, float]:
    """Noise of each instrument: declared, or else estimated from its twin (:func:`twin_noise`).

    A declared value wins over the estimate: the plant engineer's figure, say from
    the data sheet or a calibration, is what the configuration says to use.
    """
    estimated = twin_noise(table, system) if estimates is None else estimates
    noise: dict[str, float] = {}
    for device in system.instruments:
        if device in system.noise:
            noise[device] = float(system.noise[device])
        elif device in estimated:
            noise[device] = estimated[device]
        else:
            raise InputDataError(
                source, f"instrument {device!r} has no twin and no declared noise level"
            )
    return noise


def integrated_correlation_time(series: FloatArray, max_lag: int | None = None) -> float:
    """Integrated autocorrelation time ``1 + 2·sum(rho_k)`` in samples, Sokal's window.

    >>> rng = np.random.default_rng(0)
    >>> round(integrated_correlation_time(rng.standard_normal(20000)), 1)
    1.0
    """
    x = np.asarray(series, dtype=float) - np.mean(series)
    count = len(x)
    size = 1 << (2 * count - 1).bit_length()
    spectrum = np.fft.rfft(x, size)
    autocovariance = np.fft.irfft(spectrum * np.conj(spectrum), size)[:count]
    if not autocovariance[0] > 0.0:  # a constant series: no correlation to integrate
        return 1.0
    rho = autocovariance / autocovariance[0]
    limit = max_lag or count // 4
    tau = 1.0
    for lag in range(1, limit):
        tau += 2.0 * rho[lag]
        if lag >= 5.0 * tau:
            break
    return max(tau, 1.0)
