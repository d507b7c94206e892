"""The thruster's two model functions, both in the power domain (``docs/equations.md``).

Active function MVa, from the drive's electrical side (I_a, V_a)::

    MVa = g*(V_a·I_a) - R_a·g*(I_a²)        (mechanical power = electrical power - copper loss)

Reactive function MVr, from the shaft speed n alone (inverse shaft/propeller model,
eqs. (15), (16), (24) multiplied by omega = 2·pi·n)::

    MVr = th1·g'*(n²/2) + th2·g*(n²) + th3·g*(n²|n|·[n >= 0]) + th4·g*(n²|n|·[n < 0])

with ``th1 = 4·pi²·I_s``, ``th2 = 4·pi²·K_omega``, ``th3 = 2·pi·K_Q0·rho·D⁵`` (ahead)
and ``th4`` the same with the astern K_Q0. ``g`` is the Gaussian smoothing kernel,
``g'`` its derivative, so that ``n·dn/dt = d(n²/2)/dt`` is differentiated without
amplifying noise. Both are linear in their parameters, which are identified
together by least squares from ``g*(V_a·I_a) = R_a·g*(I_a²) + MVr``.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.filters import GaussianSmoother
from dpfdi.redundancy.model_function import FrameTerms, ModelFunction

__all__ = [
    "PARAMETER_NAMES",
    "ThrusterActive",
    "ThrusterReactive",
    "active_power",
    "active_power_variance",
    "active_sensitivities",
    "active_terms",
    "reactive_power",
    "reactive_power_variance",
    "reactive_sensitivities",
    "reactive_regressors",
]

FloatArray = NDArray[np.float64]

#: Names of the identified parameters of the thruster, in the order of ``theta``.
PARAMETER_NAMES = (
    "active.armature_resistance",
    "reactive.inertia_term",
    "reactive.friction_term",
    "reactive.load_ahead",
    "reactive.load_astern",
)


def active_terms(
    current: FloatArray, voltage: FloatArray, smoother: GaussianSmoother
) -> tuple[FloatArray, FloatArray]:
    """Filtered electrical power ``g*(V_a·I_a)`` and filtered ``g*(I_a²)``."""
    current = np.asarray(current, dtype=float)
    voltage = np.asarray(voltage, dtype=float)
    power, copper = smoother.smooth(np.array([voltage * current, current**2]))
    return power, copper


def active_power(
    current: FloatArray, voltage: FloatArray, theta: FloatArray, smoother: GaussianSmoother
) -> FloatArray:
    """MVa: mechanical power from the electrical side [W].

    >>> s = GaussianSmoother()
    >>> power = active_power(np.full(40, 100.0), np.full(40, 10.0), np.array([0.01]), s)
    >>> round(float(power[20]), 6)
    900.0
    """
    power, copper = active_terms(current, voltage, smoother)
    return power - theta[0] * copper


def reactive_regressors(speed: FloatArray, smoother: GaussianSmoother) -> FloatArray:
    """Regressor matrix of MVr, one row per sample, four columns."""
    n = np.asarray(speed, dtype=float)
    square = n**2
    cubic = square * np.abs(n)
    ahead, astern = np.where(n >= 0, cubic, 0.0), np.where(n < 0, cubic, 0.0)
    # Stacked by np.array (equal shapes): np.stack costs three times the call.
    smoothed = smoother.smooth(np.array([square, ahead, astern]))
    terms = np.array([smoother.derivative(square / 2.0), *smoothed])
    return terms.transpose(*range(1, terms.ndim), 0)  # the parameters along the last axis


def reactive_power(speed: FloatArray, theta: FloatArray, smoother: GaussianSmoother) -> FloatArray:
    """MVr: power the shaft and propeller absorb at the measured speed [W].

    ``theta`` is the full parameter vector (see :data:`PARAMETER_NAMES`).
    """
    return reactive_regressors(speed, smoother) @ np.asarray(theta, dtype=float)[1:]


def active_power_variance(
    current: FloatArray,
    voltage: FloatArray,
    theta: FloatArray,
    current_noise: float,
    voltage_noise: float,
    smoother: GaussianSmoother,
) -> FloatArray:
    """Predicted variance of MVa from the instruments' white noise, at each sample.

    Linearised: ``d(MVa) = g*((V_a - 2·R_a·I_a)·dI_a) + g*(I_a·dV_a)``.
    """
    sources = active_sensitivities(current, voltage, theta, current_noise, voltage_noise)
    return smoother.noise_variance(sources.values())


def active_sensitivities(
    current: FloatArray, voltage: FloatArray, theta: FloatArray, current_noise: float,
    voltage_noise: float,
) -> dict[str, tuple[FloatArray, FloatArray | None]]:
    """The sensitivities of MVa to the current's and the voltage's noise through ``g``
    (the terms of :func:`active_power_variance`; none through ``g'``)."""
    i = np.asarray(current, dtype=float)
    v = np.asarray(voltage, dtype=float)
    return {"current": ((v - 2.0 * theta[0] * i) * current_noise, None),
            "voltage": (i * voltage_noise, None)}


def reactive_power_variance(
    speed: FloatArray, theta: FloatArray, speed_noise: float, smoother: GaussianSmoother
) -> FloatArray:
    """Predicted variance of MVr from the speed instrument's white noise, at each sample.

    Linearised: ``d(MVr) = g*(s·dn) + g'*(th1·n·dn)`` with ``s`` the slope of the
    static terms, plus the second-order term that dominates near ``n = 0``.
    """
    sources = reactive_sensitivities(speed, theta, speed_noise, smoother)
    return smoother.noise_variance(sources.values())


def reactive_sensitivities(
    speed: FloatArray, theta: FloatArray, speed_noise: float, smoother: GaussianSmoother
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """The sensitivities of MVr to the speed noise through ``g`` and ``g'`` (the terms of
    :func:`reactive_power_variance`): ``speed`` the first order, ``speed²`` the second
    (the white ``e² - σ²``, of variance ``2·σ⁴``)."""
    n = smoother.smooth(np.asarray(speed, dtype=float))
    load = np.where(n >= 0, theta[3], theta[4])
    static = 2.0 * theta[2] * n + 3.0 * load * n * np.abs(n)
    square = np.full(n.shape, speed_noise**2)
    return {
        "speed": (static * speed_noise, theta[1] * n * speed_noise),
        "speed²": (np.sqrt(2.0) * theta[2] * square, theta[1] / np.sqrt(2.0) * square),
    }


class _ClosedForm(ModelFunction):
    """A thruster function whose spread is its linearised noise response in closed form:
    the variance and the sensitivities both come from :meth:`noise_response`."""

    stacks = True

    @abstractmethod
    def noise_response(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> tuple[FloatArray, dict[str, tuple[FloatArray, FloatArray]]]:
        """The variance and the sensitivities, both from the linearised noise response."""

    def variance(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> FloatArray:
        return self.noise_response(inputs, theta, noise, smoother)[0]

    def sensitivities(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> dict[str, tuple[FloatArray, FloatArray]]:
        return self.noise_response(inputs, theta, noise, smoother)[1]


class ThrusterActive(_ClosedForm):
    """MVa: mechanical power from the drive's electrical side, ``g*(V_a·I_a) - R_a·g*(I_a²)``."""

    roles = ("current", "voltage")
    parameters = ("armature_resistance",)

    def terms(
        self, inputs: Mapping[str, FloatArray], smoother: GaussianSmoother
    ) -> tuple[FloatArray, FloatArray]:
        power, copper = active_terms(inputs["current"], inputs["voltage"], smoother)
        return power, -copper[..., None]

    def noise_response(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> tuple[FloatArray, dict[str, tuple[FloatArray, FloatArray]]]:
        sources = active_sensitivities(inputs["current"], inputs["voltage"], theta,
                                       noise["current"], noise["voltage"])
        zero = np.zeros(np.shape(sources["current"][0]))
        return (smoother.noise_variance(sources.values()),
                {source: (a, zero) for source, (a, _) in sources.items()})

    def terms_and_noise(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> FrameTerms:
        current, voltage = inputs["current"], inputs["voltage"]
        filters = _window_filters(smoother, (current, voltage), ("g", "g²"))
        levels = [_levels(noise["current"]), _levels(noise["voltage"])]
        if filters is None or not _one_a_group(current, *levels) or np.size(theta) != 1:
            return super().terms_and_noise(inputs, theta, noise, smoother)
        constant, regressors, variance, by_current, by_voltage, spread = _frames().active_frame(
            current, voltage, float(theta[0]), *levels, *filters)
        zero = np.zeros(current.shape)
        return FrameTerms(constant, regressors, variance,
                          {"current": (by_current, zero), "voltage": (by_voltage, zero)},
                          (spread, zero, zero))


class ThrusterReactive(_ClosedForm):
    """MVr: power the shaft and propeller absorb at the measured speed n."""

    roles = ("speed",)
    parameters = ("inertia_term", "friction_term", "load_ahead", "load_astern")

    def terms(
        self, inputs: Mapping[str, FloatArray], smoother: GaussianSmoother
    ) -> tuple[FloatArray, FloatArray]:
        regressors = reactive_regressors(inputs["speed"], smoother)
        return np.zeros(regressors.shape[:-1]), regressors

    def noise_response(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> tuple[FloatArray, dict[str, tuple[FloatArray, FloatArray]]]:
        full = np.concatenate([[0.0], theta])
        sources = reactive_sensitivities(inputs["speed"], full, noise["speed"], smoother)
        return smoother.noise_variance(sources.values()), sources

    def terms_and_noise(
        self,
        inputs: Mapping[str, FloatArray],
        theta: FloatArray,
        noise: Mapping[str, float],
        smoother: GaussianSmoother,
    ) -> FrameTerms:
        speed = inputs["speed"]
        filters = _window_filters(smoother, (speed,), ("g", "g'", "g²", "g·g'", "g'²"))
        levels = _levels(noise["speed"])
        if filters is None or not _one_a_group(speed, levels) or np.size(theta) != 4:
            return super().terms_and_noise(inputs, theta, noise, smoother)
        regressors, variance, a, b, a2, b2, *sums = _frames().reactive_frame(
            speed, np.ascontiguousarray(theta, dtype=float), levels, *filters)
        return FrameTerms(np.zeros(speed.shape), regressors, variance,
                          {"speed": (a, b), "speed²": (a2, b2)}, tuple(sums))


def _window_filters(
    smoother: GaussianSmoother, inputs: tuple[Any, ...], kernels: tuple[str, ...]
) -> tuple[FloatArray, ...] | None:
    """The window filters of the compiled frame, when the inputs are a frame's: the
    stacked windows of the groups (groups, samples) of float64, all finite, short enough
    to be filtered by matrices; None otherwise (numpy's way)."""
    first = inputs[0]
    if not all(isinstance(x, np.ndarray) and x.ndim == 2 and x.dtype == np.float64
               and x.flags.c_contiguous and x.shape == first.shape for x in inputs):
        return None
    if not all(np.isfinite(x).all() for x in inputs):
        return None
    return smoother.window_filters(first.shape[1], *kernels)


def _levels(noise: Any) -> FloatArray:
    """The groups' noise levels, one a group (stacked as (groups, 1))."""
    return np.ascontiguousarray(np.asarray(noise, dtype=float).reshape(-1))


def _one_a_group(window: FloatArray, *levels: FloatArray) -> bool:
    """Whether every noise level is given once for each group of the window (the compiled
    frame reads one a group, and checks no bounds)."""
    return all(len(level) == len(window) for level in levels)


@lru_cache(maxsize=1)
def _frames() -> Any:
    """The compiled frames (numba imported when a frame's window is first evaluated)."""
    import dpfdi.redundancy.compiled

    return dpfdi.redundancy.compiled
