"""Fixed-step RK4 simulation of the thruster plant.

The set-point is held constant over each sample interval (the DP controller
writes it at the sample rate); the plant is integrated with several RK4 steps
per sample and its true signals are returned at the sample times as a
:class:`~dpfdi.plant.response.Response`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dpfdi.checks import positive
from dpfdi.plant.inflow import Inflow
from dpfdi.plant.integrate import rk4_step
from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.profiles import Profile
from dpfdi.plant.response import Response
from dpfdi.plant.thruster import INPUTS, OUTPUTS, STATES, outputs, state_derivative

__all__ = ["simulate"]

FloatArray = NDArray[np.float64]


def simulate(
    profile: Profile,
    duration: float,
    parameters: ThrusterParameters | None = None,
    *,
    sample_rate: float = 10.0,
    steps_per_sample: int = 5,
    inflow: Inflow | None = None,
) -> Response[ThrusterParameters]:
    """Simulate the thruster following ``profile`` for ``duration`` seconds.

    Starts at rest. The response, sampled at ``sample_rate`` Hz, has the states
    ``torque`` Q [N·m], ``speed`` n [rev/s], ``surge`` v [m/s]; the inputs
    ``setpoint`` SP_Q [N·m] and ``inflow`` [m/s] (zeros without one); the outputs
    ``thrust`` T_p [N], ``propeller_torque`` Q_p [N·m], ``current`` I_a [A] and
    ``voltage`` V_a [V]. ``inflow`` adds an unmeasured advance speed at the
    propeller, interpolated linearly within each sample interval.

    >>> from dpfdi.plant.profiles import StepTest
    >>> run = simulate(StepTest(levels=(0.5,), dwell=60.0), 30.0)
    >>> len(run.time), round(float(run.speed[-1]), 2)
    (300, 1.42)
    >>> list(run.states), list(run.inputs)
    (['torque', 'speed', 'surge'], ['setpoint', 'inflow'])
    """
    p = parameters or ThrusterParameters()
    positive("simulate", "duration", duration)
    positive("simulate", "sample_rate", sample_rate)
    count = int(round(duration * sample_rate))
    time = np.arange(count) / sample_rate
    setpoint = profile.setpoint(time, p.rated_torque)
    h = 1.0 / (sample_rate * steps_per_sample)
    # The inflow at every step's start, middle and end.
    fine = np.arange(count * steps_per_sample * 2 + 1, dtype=float) * (h / 2.0)
    advance = (inflow or Inflow()).advance_speed(fine).tolist()
    states = np.empty((count, 3))
    state: tuple[float, ...] = (0.0, 0.0, 0.0)
    for i in range(count):
        states[i] = state
        sp = float(setpoint[i])
        for k in range(steps_per_sample):
            at = 2 * (i * steps_per_sample + k)
            state = rk4_step(state_derivative, float(time[i]) + k * h, state,
                             (sp, advance[at]), p, h,
                             middle=(sp, advance[at + 1]), end=(sp, advance[at + 2]))
    sampled = np.asarray(advance[:: 2 * steps_per_sample][:count])
    signals = np.array(
        [outputs(0.0, (q, n, v), (0.0, a), p)
         for q, n, v, a in zip(*states.T, sampled, strict=True)]
    ).reshape(-1, len(OUTPUTS))
    return Response(
        time,
        states=dict(zip(STATES, states.T, strict=True)),
        inputs=dict(zip(INPUTS, (setpoint, sampled), strict=True)),
        outputs=dict(zip(OUTPUTS, np.ascontiguousarray(signals.T), strict=True)),
        parameters=p,
    )
