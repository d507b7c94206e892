"""Response: what a simulation of any plant returns, its signals by name.

In the manner of python-control's ``TimeResponseData``: the sample times, and the
states, inputs and outputs of the model, each a mapping from a signal's name to its
values at those times. The thruster (:func:`dpfdi.plant.simulate`), the pump
(:func:`dpfdi.plant.pump.simulate_pump`) and the vessel
(:func:`dpfdi.plant.vessel.simulate_vessel`) all return one; the instruments
(:mod:`dpfdi.sensors`) read any of them by signal name.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["Response"]

FloatArray = NDArray[np.float64]

Parameters = TypeVar("Parameters")


@dataclass(frozen=True, eq=False)
class Response(Generic[Parameters]):
    """True (noise-free) signals of a simulated plant at the sample times.

    Every signal's first axis is the sample; a signal of several units (the vessel's
    thrusters, its three degrees of freedom) has one column per unit. A signal is
    read by name, ``response["speed"]``, or as an attribute, ``response.speed``;
    a name belongs to one group only.

    Attributes
    ----------
    time
        Sample times [s].
    states
        The model's state at each sample, by name (the state the derivative steps).
    inputs
        The inputs held over each sample interval: set-points, and what no
        instrument measures (inflow, weather, fouling), by name.
    outputs
        Signals computed from the states and inputs, by name.
    parameters
        What the plant was simulated with (its parameters object).

    Examples
    --------
    >>> time = np.arange(3) / 10.0
    >>> response = Response(time, {"level": np.ones(3)}, {"valve": np.zeros(3)},
    ...                     {"flow": np.full(3, 2.0)}, parameters=None)
    >>> response.flow.tolist(), response["level"].tolist(), response.sample_rate
    ([2.0, 2.0, 2.0], [1.0, 1.0, 1.0], 10.0)
    >>> list(response)
    ['level', 'valve', 'flow']
    >>> response.pressure
    Traceback (most recent call last):
    AttributeError: the response has no signal 'pressure'; it has level, valve, flow
    """

    time: FloatArray
    states: Mapping[str, FloatArray]
    inputs: Mapping[str, FloatArray]
    outputs: Mapping[str, FloatArray]
    parameters: Parameters

    def __post_init__(self) -> None:
        seen: set[str] = set()
        for group in (self.states, self.inputs, self.outputs):
            for name, values in group.items():
                if name in seen:
                    raise ValueError(f"signal {name!r} is in two groups of the response")
                if len(values) != len(self.time):
                    raise ValueError(f"signal {name!r} has {len(values)} samples, "
                                     f"the time {len(self.time)}")
                seen.add(name)

    def __getitem__(self, name: str) -> FloatArray:
        """The signal ``name``, whichever group holds it."""
        for group in (self.states, self.inputs, self.outputs):
            if name in group:
                return group[name]
        raise KeyError(f"the response has no signal {name!r}; it has {', '.join(self)}")

    def __getattr__(self, name: str) -> FloatArray:
        # Only for names that are not fields: a signal as an attribute.
        if name.startswith("_") or name in ("states", "inputs", "outputs"):
            raise AttributeError(name)
        try:
            return self[name]
        except KeyError as error:
            raise AttributeError(error.args[0]) from None

    def __iter__(self) -> Iterator[str]:
        """The signals' names: states, inputs, then outputs."""
        for group in (self.states, self.inputs, self.outputs):
            yield from group

    def __contains__(self, name: object) -> bool:
        return any(name in group for group in (self.states, self.inputs, self.outputs))

    @property
    def sample_rate(self) -> float:
        """Samples per second."""
        return float(1.0 / (self.time[1] - self.time[0]))
