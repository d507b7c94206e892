"""What a supervisor is built from: its phases, its options, the plant description."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

from dpfdi.checks import non_negative, positive
from dpfdi.detect.settings import DetectionSettings
from dpfdi.redundancy.system import System
from dpfdi.supervisor.alarms import Priority
from dpfdi.supervisor.tracking import TrackingOptions

__all__ = ["DEFAULT_PRIORITIES", "Phase", "PlantDescription", "SupervisorOptions"]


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
