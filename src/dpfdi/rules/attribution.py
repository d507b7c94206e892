"""Which of two twin groups is wrong, under a load nobody measures.

A thruster at sea carries an unmeasured inflow: the propeller's load, and with it
every residual between groups of *different* functions, moves by a common
disturbance ``d(t)``. Groups of the *same* function on twin instruments do not see
it, and a single sensor fault always parts such a pair. Which twin is wrong is the
one question the functional relation must answer, and there the disturbance is
common to both candidates:

    u(t) = MV_F  - MV_G    v(t) = MV_F' - MV_G    (MV_G: the mean of the other
                                                    function's twin groups)

If F is faulty, ``u = d + phi`` and ``v = d``; if F' is, ``u = d`` and
``v = d + phi``. With ``s = (u + v)/2`` and ``f = u - v`` both read
``s = d + gamma·f`` with ``gamma = +1/2`` (F faulty) or ``-1/2`` (F' faulty).
The disturbance's own dynamics are learnt before the onset, where ``u`` and ``v``
agree: an autoregressive model, without intercept, of the changes of ``s``'s block
means from one block to the next, fitted on up to ``history`` blocks of fault-free
data. Changes, because the current moves the load's level slowly and without
bound as far as a few minutes can tell, while its changes have mean zero: a level
the disturbance reached is no evidence, a jump is. A second model, of the block means' level
with an intercept, sees what outgrows the load's range (a drift); the first is
heard only for ``jump_window`` blocks after the onset, where a jump shows. A
model's one-step innovations of ``s`` and of ``f`` remove what the past of ``d``
predicts, and
``gamma`` is estimated by least squares of the innovations of ``s`` on those of
``f`` from the onset on:

    gamma = sum(e_f·e_s) / S,   S = sum(e_f²) - k·q,   se = sqrt(kappa·sigma²·sum(e_f²)) / S

``q`` is the mean square of ``e_f`` before the onset: the twins' own noise, which is
split evenly between them and would pull ``gamma`` toward zero as the window grows
(errors in the regressor); ``S`` is the part of ``f``'s innovations the fault
made. ``sigma²`` is the innovations' variance of ``s`` and ``kappa`` their long-run variance
ratio (Bartlett, measured before the onset): a slow fault (a drift) makes ``e_f``
nearly constant, so the sum sees the innovations' low-frequency power, which an
AR model of limited order leaves. The hypotheses are ``1/se`` standard errors
apart (the *separation*); one is chosen when ``S`` stands out of the noise's own
energy (``signal``), the separation reaches ``separation``, and ``gamma`` lies
within ``fit`` standard errors, or within ``tolerance``, of it and at least
``reject`` standard errors from the other. A load that jumps with the onset (a
set-point step at that very moment) biases ``gamma`` by the ratio of its jump to
the fault's; within the tolerance the hypothesis still holds by a margin, beyond
it neither hypothesis fits and no twin is blamed.

A step (bias, gain, stuck), extra noise (precision) or a ramp that outgrows the
disturbance's range (drift) all have innovations the disturbance's model does not
predict; a disturbance never parts twins, so it never reaches this test.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError

__all__ = ["Attribution", "AttributionSettings", "attribute", "block_means"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AttributionSettings:
    """Parameters of the twin attribution.

    Attributes
    ----------
    order : autoregressive order of the disturbance model (blocks).
    history : fault-free blocks before the onset the model is fitted on, at most.
    minimum_history : fewer fault-free blocks than this and no twin is blamed.
    guard : blocks before the estimated onset left out of the fit (the onset's
        uncertainty and the smoothing kernel's reach).
    lags : Bartlett lags of the long-run variance ratio.
    jump_window : blocks after the onset over which the model of the load's changes
        is heard. A jump (bias, gain, stuck) shows there; later, the sum of that
        model's innovations is the load's own change of level, which tells nothing.
    separation : standard errors between the hypotheses before one is chosen.
    signal : how many standard deviations of the noise's own energy ``S`` must exceed
        (``q·sqrt(2·k)``): below it ``S`` is the noise's fluctuation and ``gamma`` means
        nothing, however small its apparent standard error.
    fit : standard errors within which ``gamma`` must lie of the chosen one.
    tolerance : or the distance within which it must lie, whichever is larger
        (at most 0.5, halfway to the other hypothesis).
    reject : standard errors ``gamma`` must lie from the other hypothesis.
    """

    order: int = 4
    history: int = 600
    minimum_history: int = 60
    guard: int = 5
    lags: int = 20
    jump_window: int = 10
    separation: float = 8.0
    signal: float = 5.0
    fit: float = 3.0
    tolerance: float = 0.25
    reject: float = 6.0

    def __post_init__(self) -> None:
        checks = {
            "order": self.order >= 1,
            "history": self.history >= self.minimum_history,
            "minimum_history": self.minimum_history > 3 * self.order,
            "guard": self.guard >= 0,
            "lags": self.lags >= 0,
            "jump_window": self.jump_window >= 1,
            "separation": self.separation > 2 * self.fit > 0,
            "fit": self.fit > 0,
            "signal": self.signal > 0,
            "tolerance": 0 <= self.tolerance < 0.5,
            "reject": self.reject > self.fit,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(
                    f"attribution {name} = {getattr(self, name)!r} is out of range (order ≥ 1, "
                    "minimum_history > 3·order, history ≥ minimum_history, guard and lags ≥ 0, "
                    "separation > 2·fit > 0, 0 ≤ tolerance < 0.5, reject > fit)"
                )


@dataclass(frozen=True)
class Attribution:
    """The attribution at the last block given.

    ``verdict`` is ``"first"`` (the first twin group is faulty), ``"second"``,
    ``"undecided"`` (not yet enough evidence), ``"neither"`` (the evidence fits
    neither twin) or ``"no-history"`` (too little fault-free data before the onset).
    """

    verdict: str
    gamma: float = float("nan")
    separation: float = 0.0
    history: int = 0

    @property
    def decided(self) -> bool:
        """Whether a twin group was chosen."""
        return self.verdict in ("first", "second")

    def describe(self, first: str, second: str) -> str:
        """One sentence for an explanation."""
        if self.verdict in ("first", "second"):
            bad, good = (first, second) if self.verdict == "first" else (second, first)
            return (
                f"against the other function, {bad} carries the change and {good} follows "
                f"the load's own variation (split {self.gamma:+.2f}, hypotheses "
                f"{self.separation:.1f} standard errors apart)"
            )
        if self.verdict == "neither":
            return (
                f"the load moved with the onset as much as the fault: neither {first} nor "
                f"{second} fits (split {self.gamma:+.2f})"
            )
        if self.verdict == "no-history":
            return (
                f"only {self.history} fault-free blocks before the onset: too few to learn "
                "the load's variation"
            )
        return (
            f"not yet enough evidence between {first} and {second} "
            f"({self.separation:.1f} of the {AttributionSettings.separation:g} standard "
            "errors needed)"
        )


#: The attribution by jumps after its window: undecided.
_LATE = Attribution("undecided")


def block_means(values: FloatArray, valid: NDArray[np.bool_], block: int) -> FloatArray:
    """Means over consecutive blocks of ``block`` samples from index 0; NaN where a
    block holds an invalid sample, or is incomplete.

    >>> block_means(np.arange(7.0), np.ones(7, bool), 3)
    array([1., 4.])
    """
    count = len(values) // block
    shaped = np.asarray(values[: count * block], dtype=float).reshape(count, block)
    ok = np.asarray(valid[: count * block]).reshape(count, block).all(axis=1)
    return np.where(ok, shaped.mean(axis=1), np.nan)


def attribute(
    first: FloatArray,
    second: FloatArray,
    onset: int,
    settings: AttributionSettings | None = None,
) -> Sequence[Attribution]:
    """The attribution at every block from the onset to the last one given.

    ``first`` and ``second`` are the block means of each twin group's function
    minus the other function (the same reference for both); ``onset`` is the
    block of the estimated fault onset. Element k of the result is the
    attribution with the blocks up to ``onset + k`` — the same at block m whether
    the later blocks are given or not, so a stream asking at each new block
    gets the batch's answers.

    >>> rng = np.random.default_rng(3)
    >>> load = np.cumsum(rng.normal(0, 0.2, 400))          # the unmeasured disturbance
    >>> first = load + rng.normal(0, 1, 400)
    >>> second = load + rng.normal(0, 1, 400)
    >>> second[300:] += 8.0                                 # a bias on the second twin
    >>> path = attribute(first, second, 300)
    >>> next(k for k, a in enumerate(path) if a.decided), path[2].verdict
    (2, 'second')
    """
    settings = settings or AttributionSettings()
    first = np.asarray(first, dtype=float)
    second = np.asarray(second, dtype=float)
    jumps = _path(np.diff(first, prepend=np.nan), np.diff(second, prepend=np.nan), onset,
                  settings, intercept=False)
    levels = _path(first, second, onset, settings, intercept=True)
    return _Combined(jumps, levels, settings.jump_window)


class _Made(Sequence[Attribution]):
    """Attributions, each made when asked for (:meth:`_make` of its index)."""

    def __getitem__(self, k: Any) -> Any:
        if isinstance(k, slice):
            return [self[i] for i in range(len(self))[k]]
        return self._make(range(len(self))[k])  # negative indices; IndexError past the end

    @abstractmethod
    def _make(self, k: int) -> Attribution:
        """The attribution at index ``k`` (in range)."""


class _Combined(_Made):
    """The attributions of both models at each block, combined when asked for."""

    def __init__(self, jumps: Sequence[Attribution], levels: Sequence[Attribution],
                 window: int) -> None:
        self._jumps, self._levels, self._window = jumps, levels, window

    def __len__(self) -> int:
        return len(self._levels)

    def _make(self, k: int) -> Attribution:
        jumps = self._jumps[k] if k <= self._window else _LATE
        return _combine(jumps, self._levels[k])


def _combine(jumps: Attribution, levels: Attribution) -> Attribution:
    """One verdict from the model of the load's changes and that of its level."""
    decided = [a for a in (jumps, levels) if a.decided]
    if len({a.verdict for a in decided}) > 1:
        return Attribution("neither", jumps.gamma, max(jumps.separation, levels.separation),
                           jumps.history)
    if decided:
        return max(decided, key=lambda a: a.separation)
    for verdict in ("no-history", "neither"):
        if verdict in (jumps.verdict, levels.verdict):
            return jumps if jumps.verdict == verdict else levels
    return max((jumps, levels), key=lambda a: a.separation)


def _path(
    first: FloatArray, second: FloatArray, onset: int, settings: AttributionSettings,
    *, intercept: bool,
) -> Sequence[Attribution]:
    end_fit = max(onset - settings.guard, 0)
    start_fit = max(end_fit - settings.history, 0)
    s = (first + second) / 2.0
    pre = s[start_fit:end_fit]
    usable = _longest_finite_tail(pre)
    steps = len(first) - onset
    if steps <= 0:
        return []
    if len(usable) < settings.minimum_history:
        return [Attribution("no-history", history=len(usable))] * steps
    coefficients, variance, kappa = _fit(usable, settings.order, settings.lags, intercept)
    e_first = _innovations(first, coefficients, start_fit)
    e_second = _innovations(second, coefficients, start_fit)
    e_f = e_first - e_second
    e_s = (e_first + e_second) / 2.0
    finite = np.isfinite(e_f) & np.isfinite(e_s)
    fitted = finite[: end_fit - start_fit]
    noise = float(np.mean(e_f[: end_fit - start_fit][fitted] ** 2)) if fitted.any() else 0.0
    e_f = np.where(finite, e_f, 0.0)[end_fit - start_fit :]
    e_s = np.where(finite, e_s, 0.0)[end_fit - start_fit :]
    counted = np.cumsum(finite[end_fit - start_fit :])
    energy = np.cumsum(e_f * e_f)
    signal = energy - counted * noise
    cross = np.cumsum(e_f * e_s)
    first_step = onset - end_fit
    return _Steps(signal[first_step:].tolist(), cross[first_step:].tolist(),
                  energy[first_step:].tolist(), counted[first_step:].tolist(),
                  noise, kappa * variance, len(usable), settings)


class _Steps(_Made):
    """One model's attribution at each block after the onset, from its running sums
    (Python floats), each made when asked for: a stream reads the last one, a diagnosis
    the blocks up to its verdict."""

    def __init__(self, signals: list[float], crosses: list[float], energies: list[float],
                 counts: list[int], noise: float, spread: float, history: int,
                 settings: AttributionSettings) -> None:
        self._signals, self._crosses, self._energies = signals, crosses, energies
        self._counts, self._noise, self._spread = counts, noise, spread
        self._history, self._settings = history, settings

    def __len__(self) -> int:
        return len(self._signals)

    def _make(self, k: int) -> Attribution:
        signal = self._signals[k]
        if signal <= 0.0:
            return Attribution("undecided", history=self._history)
        settings, noise = self._settings, self._noise
        gamma = self._crosses[k] / signal
        se = math.sqrt(self._spread * self._energies[k]) / signal
        separation = 1.0 / se
        verdict = "undecided"
        significant = signal >= settings.signal * noise * math.sqrt(2.0 * max(self._counts[k],
                                                                                 1))
        if separation >= settings.separation and significant:
            margin = max(settings.fit * se, settings.tolerance)
            to_first, to_second = abs(gamma - 0.5), abs(gamma + 0.5)
            if to_first <= margin and to_second >= settings.reject * se:
                verdict = "first"
            elif to_second <= margin and to_first >= settings.reject * se:
                verdict = "second"
            elif to_first > margin and to_second > margin:
                verdict = "neither"
        return Attribution(verdict, float(gamma), float(separation), self._history)


def _longest_finite_tail(series: FloatArray) -> FloatArray:
    """The finite blocks at the end of ``series`` (a gap ends the usable history)."""
    bad = np.flatnonzero(~np.isfinite(series))
    return series if len(bad) == 0 else series[bad[-1] + 1 :]


def _fit(
    series: FloatArray, order: int, lags: int, intercept: bool
) -> tuple[FloatArray, float, float]:
    """AR(order) by least squares (intercept first when asked, else zero); innovation
    variance; long-run variance ratio."""
    rows = len(series) - order
    design = np.column_stack(
        [np.full(rows, 1.0 if intercept else 0.0)]
        + [series[order - i - 1 : order - i - 1 + rows] for i in range(order)]
    )
    target = series[order:]
    coefficients, *_ = np.linalg.lstsq(design, target, rcond=None)
    residual = target - design @ coefficients
    variance = float(residual @ residual / max(rows - order - int(intercept), 1))
    centred = residual - residual.mean()
    ratio = 1.0
    for lag in range(1, min(lags, rows - 1) + 1):
        rho = float(centred[lag:] @ centred[:-lag]) / float(centred @ centred)
        ratio += 2.0 * (1.0 - lag / (lags + 1)) * rho
    return coefficients, max(variance, 1e-300), max(ratio, 1.0)


def _innovations(series: FloatArray, coefficients: FloatArray, start: int) -> FloatArray:
    """One-step prediction errors of ``series`` from block ``start`` on."""
    order = len(coefficients) - 1
    out = np.full(len(series) - start, np.nan)
    first = max(start, order)
    if first >= len(series):
        return out
    # Row t of the window holds series[t - order : t]; reversed, the lags 1 … order.
    past = np.lib.stride_tricks.sliding_window_view(series[first - order : -1], order)
    out[first - start :] = series[first:] - coefficients[0] - past[:, ::-1] @ coefficients[1:]
    return out
