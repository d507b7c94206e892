"""What a supervisor is built from: its phases, its options, the plant description."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

from dpfdi.checks import non_negative, positive
from dpfdi.detect.settings import DetectionSettings
from dpfdi.errors import ConfigError
from dpfdi.redundancy.system import System
from dpfdi.supervisor.alarms import Priority

__all__ = ["DEFAULT_PRIORITIES", "Phase", "PlantDescription", "SupervisorOptions"]


#: Seconds of each block mean the identification learns under an unmeasured load: longer
#: than the waves' periods (10 s to 2 min), whose inflow then averages out of the equations.
LOAD_BLOCK = 60.0


@dataclass(frozen=True)
class TrackingOptions:
    """How the supervisor keeps its model identified on line. Times in seconds.

    ``memory`` and ``drift``: the recursion forgets over ``memory`` and lets each
    parameter move by ``drift`` (relative) over it; ``adaptation_prior`` and ``drift``
    serve the parameters the system's ``variation`` does not name; ``false_alarm`` and
    ``persistence``: of the process-change test (see
    :class:`~dpfdi.identify.process_change.ProcessChangeDetector`); ``block``: the
    identification learns means over blocks of this length, with the equation error
    learnt from both instrument sets' mean residual (0: every sample, the error from
    the twins' difference; ``None``: :data:`LOAD_BLOCK` under an unmeasured load, else 0).
    """

    adaptation_time: float = 600.0
    adaptation_prior: float = 2.0
    period: float = 10.0
    memory: float = 1800.0
    drift: float = 0.10
    false_alarm: float = 1e-3
    persistence: float = 180.0
    block: float | None = None

    def __post_init__(self) -> None:
        for name in ("adaptation_time", "persistence"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"tracking {name} must be zero or positive seconds, "
                                  f"got {value!r}")
        for name in ("adaptation_prior", "period", "memory", "drift"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"tracking {name} must be positive, got {value!r}")
        if self.block is not None and not (
            math.isfinite(self.block) and 0.0 <= self.block <= self.memory
        ):
            raise ConfigError(f"tracking block must be zero or positive seconds up to the memory "
                              f"({self.memory} s), got {self.block!r}")
        if not 0.0 < self.false_alarm < 1.0:
            raise ConfigError(f"tracking false_alarm must be in (0, 1), got {self.false_alarm!r}")


class Phase(StrEnum):
    """States of the scheduler."""

    IDENTIFYING = "identifying"
    ADAPTING = "adapting"
    SAFE_CHECK = "safe-check"
    SUPERVISING = "supervising"
    FAULT_DETECTED = "fault-detected"
    AWAITING_REPAIR = "awaiting-repair"


#: Alarm priority of each alarm kind.
DEFAULT_PRIORITIES: Mapping[str, Priority] = {
    "sensor-fault": Priority.HIGH,
    "communication-loss": Priority.HIGH,
    "range": Priority.MEDIUM,
    "reconfigured": Priority.LOW,
    "process-change": Priority.LOW,
}


@dataclass(frozen=True)
class SupervisorOptions:
    """How the scheduler runs. Times in seconds; ``offsets``: each instrument's known
    offset, removed from its readings (``reading - offset``) before anything else."""

    source: str = "T1"
    confirmation_time: float = 60.0
    identification_time: float = 600.0
    smoother_width: float = 0.3
    communication_timeout: float = 2.0
    history: float = 240.0
    priorities: Mapping[str, Priority] = field(default_factory=lambda: dict(DEFAULT_PRIORITIES))
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    tracking: TrackingOptions | None = None
    offsets: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        non_negative("SupervisorOptions", "confirmation_time", self.confirmation_time)
        for name in ("identification_time", "smoother_width", "communication_timeout",
                     "history"):
            positive("SupervisorOptions", name, getattr(self, name))


class PlantDescription(Protocol):
    """What a supervisor is built from: a configuration (``PlantConfig``)."""

    def system(self) -> System:
        """The supervised system."""
        ...

    def detection(self) -> DetectionSettings:
        """The false-alarm target and the horizon."""
        ...

    def supervisor_options(
        self, *, source: str | None = None, confirmation_time: float = 60.0,
        tracking: bool | TrackingOptions | None = None, vessel: bool = False,
    ) -> SupervisorOptions:
        """How the supervisor runs."""
        ...
