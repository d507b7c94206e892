"""Turn a correlated normalised residual into white, unit-variance innovations.

Residuals of filtered signals are correlated over the filter's length (and the
drive and shaft dynamics), so a sequential test fed with them directly would
raise false alarms far more often than its threshold promises. The residual is
averaged over blocks of about two correlation times — which keeps nearly all the
information about a mean or variance change — and the block means are
prewhitened by an autoregressive model fitted on fault-free data (Yule–Walker,
order by BIC). The innovations are white with unit variance; a shift ``mu`` of
the residual's mean shifts them by ``mu·gain``.

The level and the AR coefficients are estimated from the identification's few
hundred blocks, to a few per cent, and a test's run length is exponential in the
scale of what it sees: ``log ARL ≈ a·(σ̂/σ)²`` with ``a = log ARL0``, so with a
relative error ``ε ~ N(0, s²)`` of the scale the *mean* false-alarm rate is
``exp(2·a²·s²)`` times the nominal one. :meth:`Whitener.run_length` sets each
test for the run length that makes the averaged rate the target: the variance
test with ``s`` of the innovation level, the mean and drift tests with ``s`` of
the long-run scale ``σ_e/(1 - Σφ)``, which the AR coefficients' error enters.

Where the residual is the instruments' white noise seen through the group functions'
kernels, its block means' covariance is known at each block from the sensitivities at
the operating point (:mod:`dpfdi.detect.block_noise`): it changes with the mix of
smoothed and differentiated noise (for MVr, the load term's slope against the inertia
term's) and inside a block where the speed crosses zero. The whitener then first
predicts each block mean from the previous ones under that covariance (stage 1,
nothing estimated), then applies an AR model fitted on what stage 1 leaves (stage 2:
model error; the identity for residuals the instruments' noise alone makes, when the
identification data agree).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dpfdi.detect.block_noise import (
    NoiseWeights,
    covariance_root,
    covariance_rows,
    gradient_means,
    parameter_filter,
    predict,
)

__all__ = ["NOISE_KINDS", "NOISE_ORDER", "Whitener"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Highest autoregressive order tried on the block means.
MAXIMUM_ORDER = 4
#: Order of the stage-1 predictor of the block means' noise (nothing is estimated, so a
#: higher order costs no precision; a block mean of differentiated noise needs it).
NOISE_ORDER = 8
#: Stage-1 kinds: the residual's noise through the group functions' kernels (needs
#: :class:`~dpfdi.detect.block_noise.NoiseWeights`), or raw white noise.
NOISE_KINDS = ("kernels", "white")


@dataclass(frozen=True)
class Whitener:
    """Block averaging and prewhitening, the AR part fitted on fault-free data.

    Attributes
    ----------
    block : samples averaged into one block.
    coefficients : AR coefficients ``phi_1..phi_p`` of what stage 1 leaves (of the block
        means themselves without ``noise``).
    innovation : standard deviation of the AR innovations.
    level_error : relative standard error of ``innovation``.
    long_run_error : relative standard error of the long-run scale ``innovation/(1 - Σφ)``.
    noise : stage 1, one of :data:`NOISE_KINDS`, or None.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> noise = np.convolve(rng.standard_normal(50_000), np.ones(5) / np.sqrt(5), "same")
    >>> whitener = Whitener.fit(noise, correlation_time=5.0)
    >>> whitener.block
    10
    >>> _, e = whitener.transform(noise)
    >>> round(float(np.nanstd(e)), 1)
    1.0
    """

    block: int
    coefficients: tuple[float, ...]
    innovation: float
    level_error: float = 0.0
    long_run_error: float = 0.0
    noise: str | None = None

    @property
    def gain(self) -> float:
        """Shift of the innovations per unit shift of the residual's mean (stage 2 alone)."""
        return (1.0 - sum(self.coefficients)) / self.innovation

    @property
    def variance_gain(self) -> float:
        """Innovation variance per unit residual variance, for white extra noise in a block
        (stage 2 alone)."""
        return (1.0 + sum(c * c for c in self.coefficients)) / (self.block * self.innovation**2)

    @classmethod
    def fit(
        cls, residual: FloatArray, correlation_time: float, valid: BoolArray | None = None,
        *, noise: str | None = None, weights: NoiseWeights | None = None,
        exact: bool = False, noise_error: float = 0.0,
    ) -> Whitener:
        """Fit on a fault-free normalised residual.

        ``noise`` turns stage 1 on (``"kernels"`` with the residual's ``weights``, or
        ``"white"``). ``exact``: stage 1 describes the residual whole (the instruments' noise
        and the parameters' error); stage 2 is then the identity unless the data reject it
        (BIC), and the only estimation error is the noise levels', ``noise_error``
        (relative, of the standard deviation).
        """
        from scipy.linalg import solve_toeplitz  # imported here: slow to import

        block = max(1, int(math.ceil(2.0 * correlation_time)))
        whitener = cls(block, (), 1.0, noise=noise)
        means = whitener._stage_one(np.asarray(residual, dtype=float), valid, weights)
        means = means[np.isfinite(means)]
        if means.size < 10 * (MAXIMUM_ORDER + 1):
            raise ValueError(f"need at least {10 * (MAXIMUM_ORDER + 1)} blocks to whiten")
        count = means.size
        centred = means - means.mean()
        autocovariance = np.array(
            [centred[: count - lag] @ centred[lag:] / count for lag in range(MAXIMUM_ORDER + 1)]
        )
        # At least AR(1), the order chosen by BIC above it (on short data
        # BIC drops a small lag-1 correlation that, left in, shortens the run length of every
        # test downstream; measured by benchmarks/false_alarms.py).
        best: tuple[float, tuple[float, ...], float] = (math.inf, (), float(autocovariance[0]))
        for order in range(1, MAXIMUM_ORDER + 1):
            phi = solve_toeplitz(autocovariance[:order], autocovariance[1 : order + 1])
            variance = float(autocovariance[0] - phi @ autocovariance[1 : order + 1])
            if variance <= 0:
                break
            score = count * math.log(variance) + (order + 1) * math.log(count)
            if score < best[0]:
                best = (score, tuple(float(c) for c in phi), variance)
        if exact and noise is not None:
            # Theory: white with unit variance, nothing estimated (-2·log L + 0 parameters).
            # The fitted model's -2·log L is count·log(variance) + count.
            if float(means @ means) < best[0] + count:
                return cls(block, (), 1.0, noise_error, noise_error, noise)
        phi, variance = np.array(best[1]), best[2]
        level_error = 1.0 / math.sqrt(2.0 * count)
        # Yule–Walker: cov(phi) ≈ variance·Γ⁻¹/count, Γ the order's autocovariance matrix.
        gamma = np.array([[autocovariance[abs(i - j)] for j in range(phi.size)]
                          for i in range(phi.size)])
        sum_variance = float(np.sum(np.linalg.inv(gamma))) * variance / count
        persistence = max(1.0 - float(phi.sum()), 1e-3)
        long_run_error = math.sqrt(level_error**2 + sum_variance / persistence**2)
        # The level is also raised by its standard error: measured in operation
        # (benchmarks/false_alarms.py), the innovations' spread is 0-8 % above the step
        # test's, as the predicted spread misses part of its change with the operating point.
        innovation = math.sqrt(variance) * (1.0 + level_error)
        return cls(block, best[1], innovation, level_error, long_run_error, noise)

    def run_length(self, run_length: float, test: str) -> float:
        """The ARL0 in blocks to set ``test`` (mean, variance or drift) for, so that its
        false-alarm rate averaged over this whitener's estimation error is one per
        ``run_length`` raw samples.

        >>> Whitener(10, (0.2,), 1.0).run_length(1e5, "mean")
        10000.0
        >>> round(Whitener(10, (0.2,), 1.0, 0.04, 0.08).run_length(1e5, "mean"))
        29619
        """
        blocks = max(run_length / self.block, 2.0)
        error = self.level_error if test == "variance" else self.long_run_error
        return blocks * math.exp(2.0 * (math.log(blocks) * error) ** 2)

    def transform(
        self, residual: FloatArray, valid: BoolArray | None = None,
        weights: NoiseWeights | None = None,
    ) -> tuple[NDArray[np.int64], FloatArray]:
        """Innovations of the block means: ``(index of each block's last sample, e)``.

        ``weights`` describe the residual's noise, for a whitener whose stage 1 is
        ``"kernels"``. A block with an invalid sample, and the blocks whose history
        contains one, give NaN.
        """
        means = self._stage_one(np.asarray(residual, dtype=float), valid, weights)
        ends = np.arange(1, len(means) + 1) * self.block - 1
        return ends, _apply_ar(means, self.coefficients) / self.innovation

    def _stage_one(
        self, residual: FloatArray, valid: BoolArray | None, weights: NoiseWeights | None
    ) -> FloatArray:
        means = _block_means(residual, self.block, valid)
        if self.noise == "white":
            return means * math.sqrt(self.block)
        if self.noise == "kernels":
            if weights is None:
                raise ValueError("this whitener needs the residual's noise weights")
            gradient = gradient_means(weights, self.block)
            stage, regressors = predict(covariance_rows(weights, self.block), means,
                                        NOISE_ORDER, gradient)
            if regressors is not None and weights.covariance is not None:
                root = covariance_root(weights.covariance)
                stage = parameter_filter(stage, regressors, root)[0]
            return stage
        return means


def _apply_ar(values: FloatArray, coefficients: tuple[float, ...]) -> FloatArray:
    """``x_m - Σ_k c_k·x_(m-k)``, NaN where the history is missing."""
    out = values.copy()
    for lag, phi in enumerate(coefficients, start=1):
        previous = np.full_like(values, np.nan)
        previous[lag:] = values[:-lag]
        out = out - phi * previous
    return out


def _block_means(values: FloatArray, block: int, valid: BoolArray | None) -> FloatArray:
    count = len(values) // block
    trimmed = values[: count * block].reshape(count, block)
    means = trimmed.mean(axis=1)
    if valid is not None:
        ok = np.asarray(valid, dtype=bool)[: count * block].reshape(count, block).all(axis=1)
        means = np.where(ok, means, np.nan)
    return means
