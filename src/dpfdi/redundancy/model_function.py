"""The interface of a model function: linear in its parameters, with a predicted spread.

A model function estimates one physical quantity (for the thruster: the shaft
power) from the instruments of one group::

    f(inputs; theta) = constant(inputs) + regressors(inputs) @ theta

Linearity in ``theta`` is what lets least squares identify every function at once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from dpfdi.filters import GaussianSmoother

__all__ = ["FrameTerms", "ModelFunction"]

FloatArray = NDArray[np.float64]

#: Noise realisations used by the numerical variance propagation.
_REALISATIONS = 4


class FrameTerms(NamedTuple):
    """:meth:`ModelFunction.terms` and :meth:`ModelFunction.noise_response` together;
    ``sums``, when the function gives them, the sensitivities' sums ``Σa²``, ``Σa·b`` and
    ``Σb²`` over its noise sources (the unfiltered terms of its variance)."""

    constant: FloatArray
    regressors: FloatArray
    variance: FloatArray
    response: dict[str, tuple[FloatArray, FloatArray]] | None
    sums: tuple[FloatArray, FloatArray, FloatArray] | None = None


class ModelFunction(ABC):
    """A function of named inputs (roles), linear in named parameters."""

    #: Input roles, e.g. ``("current", "voltage")``; a group maps each to an instrument.
    roles: tuple[str, ...] = ()
    #: Parameter names, in the order of ``theta``.
    parameters: tuple[str, ...] = ()
    #: Whether :meth:`terms` and :meth:`noise_response` take the inputs of several groups
    #: at once: each input (groups, samples), each noise level (groups, 1), every result
    #: with the groups along its first axis (one call for all the groups of a function).
    stacks: bool = False

    @abstractmethod
    def terms(
        self, inputs: Mapping[str, FloatArray], smoother: GaussianSmoother
    ) -> tuple[FloatArray, FloatArray]:
        """The parameter-free part (samples,) and the regressors (samples, parameters)."""

    def evaluate(
        self, inputs: Mapping[str, FloatArray], theta: FloatArray, smoother: GaussianSmoother
    ) -> FloatArray:
        """The function's value at each sample."""
        constant, regressors = self.terms(inputs, smoother)
        if not self.parameters:
            return constant
        return constant + regressors @ np.asarray(theta, dtype=float)

    def variance(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> FloatArray:
        """Predicted variance of the value from white noise ``noise[role]`` on each input.

        The default propagates the noise numerically: the function is evaluated on
        inputs perturbed by a few seeded noise realisations and the squared change
        is averaged over the filter's length. Functions with a closed form override it.
        """
        base = self.evaluate(inputs, theta, smoother)
        rng = np.random.default_rng(20240611)
        total = np.zeros_like(base)
        for role in self.roles:
            sigma = float(noise.get(role, 0.0))
            if sigma <= 0.0:
                continue
            for _ in range(_REALISATIONS):
                perturbed = dict(inputs)
                values = np.asarray(inputs[role], dtype=float)
                # One realisation along time: windows evaluated together each see the one
                # they see alone.
                perturbed[role] = values + sigma * rng.standard_normal(values.shape[-1])
                change = self.evaluate(perturbed, theta, smoother) - base
                total += change**2 / _REALISATIONS
        return smoother.average(total)

    def sensitivities(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> dict[str, tuple[FloatArray, FloatArray]] | None:
        """The linearised response to the inputs' noise, or None when the function cannot
        give it.

        ``{source: (a, b)}``: the value's change is ``g*(a·e) + g'*(b·e)`` for unit white
        noise ``e`` of each source (an input role, or ``role²`` for a second-order term),
        the noise level included in ``a`` and ``b``. It fixes the covariance of the
        residual's block means at each operating point
        (:mod:`dpfdi.detect.block_noise`); without it the whitener fits that covariance
        on the identification data, for every operating point alike.
        """
        return None

    def noise_response(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> tuple[FloatArray, dict[str, tuple[FloatArray, FloatArray]] | None]:
        """:meth:`variance` and :meth:`sensitivities` together (a function that derives
        one from the other computes it once)."""
        return (self.variance(inputs, theta, noise, smoother),
                self.sensitivities(inputs, theta, noise, smoother))

    def terms_and_noise(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> FrameTerms:
        """:meth:`terms` and :meth:`noise_response` together (a function may compute them
        at once, as the thruster's do on a frame's window)."""
        constant, regressors = self.terms(inputs, smoother)
        return FrameTerms(constant, regressors,
                          *self.noise_response(inputs, theta, noise, smoother))
