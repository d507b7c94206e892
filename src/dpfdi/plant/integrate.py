"""The one integrator of the plant models: a classical Runge–Kutta step.

Every model of :mod:`dpfdi.plant` has the signature of python-control's
``updfcn``: a state derivative ``f(t, x, u, params)`` of the time, the state, the
input and the parameters — the thruster's :func:`~dpfdi.plant.thruster.state_derivative`,
the pump's :func:`~dpfdi.plant.pump.state_derivative` and the vessel's
:func:`~dpfdi.plant.vessel_dynamics.state_derivative`. :func:`rk4_step` steps any of
them. The state is a numpy array, or a tuple of floats for a small model stepped many
times (no array per stage: the thruster's simulation stays as fast).
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import repeat
from operator import add, mul
from typing import TypeVar, cast

import numpy as np

__all__ = ["rk4_step"]

State = TypeVar("State", np.ndarray, tuple[float, ...])
Input = TypeVar("Input")
Parameters = TypeVar("Parameters")


def rk4_step(
    derivative: Callable[[float, State, Input, Parameters], State],
    time: float,
    state: State,
    inputs: Input,
    parameters: Parameters,
    h: float,
    *,
    middle: Input | None = None,
    end: Input | None = None,
) -> State:
    """One classical fourth-order Runge–Kutta step of ``dx/dt = f(t, x, u, params)``.

    ``x + h/6·(k1 + 2·(k2 + k3) + k4)`` with the slopes at ``t``, twice at ``t + h/2``
    (from ``x + h/2·k1`` and ``x + h/2·k2``) and at ``t + h`` (from ``x + h·k3``).
    ``inputs`` is the input at ``t``; ``middle`` and ``end`` give it at ``t + h/2``
    and ``t + h`` when it varies over the step, and default to it (held).

    >>> decay = lambda t, x, u, rate: tuple(-rate * v for v in x)
    >>> step = rk4_step(decay, 0.0, (1.0,), None, 1.0, 0.1)  # e^-0.1, to h^5/120
    >>> bool(abs(step[0] - np.exp(-0.1)) < 1e-7)
    True
    >>> array = rk4_step(lambda t, x, u, p: -x, 0.0, np.array([1.0, 2.0]), None, None, 0.1)
    >>> bool(array[0] == step[0]), bool(array[1] == 2 * step[0])
    (True, True)
    >>> ramp = lambda t, x, u, p: (u,)  # dx/dt = u(t) = t: x(h) = h²/2, exactly
    >>> rk4_step(ramp, 0.0, (0.0,), 0.0, None, 0.5, middle=0.25, end=0.5)
    (0.125,)
    """
    half = 0.5 * h
    centre = inputs if middle is None else middle
    final = inputs if end is None else end
    if isinstance(state, np.ndarray):
        k1 = derivative(time, state, inputs, parameters)
        k2 = derivative(time + half, state + half * k1, centre, parameters)
        k3 = derivative(time + half, state + half * k2, centre, parameters)
        k4 = derivative(time + h, state + h * k3, final, parameters)
        return cast(State, np.asarray(state + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)))
    s1 = derivative(time, state, inputs, parameters)
    s2 = derivative(time + half, _moved(state, half, s1), centre, parameters)
    s3 = derivative(time + half, _moved(state, half, s2), centre, parameters)
    s4 = derivative(time + h, _moved(state, h, s3), final, parameters)
    sixth = h / 6.0
    return cast(State, tuple([
        x + sixth * (a + 2.0 * (b + c) + d)
        for x, a, b, c, d in zip(state, s1, s2, s3, s4, strict=True)
    ]))


def _moved(state: tuple[float, ...], h: float, slope: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(map(add, state, map(mul, repeat(h), slope)))
