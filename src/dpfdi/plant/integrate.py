"""The one integrator of the plant models: a classical Runge–Kutta step.

Every model of :mod:`dpfdi.plant` is a state derivative ``f(t, x)`` stepped by
:func:`rk4_step`: the thruster's :func:`~dpfdi.plant.thruster.state_derivative`
with its set-point and inflow bound, and the vessel's derivative vectorised over the
thrusters. The state is a numpy array, or a tuple of floats for a small model stepped
many times (no array per stage: the thruster's simulation stays as fast).
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import repeat
from operator import add, mul
from typing import TypeVar, cast

import numpy as np

__all__ = ["rk4_step"]

State = TypeVar("State", np.ndarray, tuple[float, ...])


def rk4_step(
    derivative: Callable[[float, State], State], time: float, state: State, h: float
) -> State:
    """One classical fourth-order Runge–Kutta step of ``dx/dt = derivative(t, x)``.

    ``x + h/6·(k1 + 2·(k2 + k3) + k4)`` with the slopes at ``t``, twice at ``t + h/2``
    (from ``x + h/2·k1`` and ``x + h/2·k2``) and at ``t + h`` (from ``x + h·k3``).

    >>> decay = lambda t, x: tuple(-v for v in x)
    >>> step = rk4_step(decay, 0.0, (1.0,), 0.1)  # exactly e^-0.1, to h^5/120
    >>> bool(abs(step[0] - np.exp(-0.1)) < 1e-7)
    True
    >>> array = rk4_step(lambda t, x: -x, 0.0, np.array([1.0, 2.0]), 0.1)
    >>> bool(array[0] == step[0]), bool(array[1] == 2 * step[0])
    (True, True)
    """
    half = 0.5 * h
    if isinstance(state, np.ndarray):
        k1 = derivative(time, state)
        k2 = derivative(time + half, state + half * k1)
        k3 = derivative(time + half, state + half * k2)
        k4 = derivative(time + h, state + h * k3)
        return cast(State, np.asarray(state + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)))
    s1 = derivative(time, state)
    s2 = derivative(time + half, _moved(state, half, s1))
    s3 = derivative(time + half, _moved(state, half, s2))
    s4 = derivative(time + h, _moved(state, h, s3))
    sixth = h / 6.0
    return cast(State, tuple([
        x + sixth * (a + 2.0 * (b + c) + d)
        for x, a, b, c, d in zip(state, s1, s2, s3, s4, strict=True)
    ]))


def _moved(state: tuple[float, ...], h: float, slope: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(map(add, state, map(mul, repeat(h), slope)))
