"""Plant configuration files: what dpfdi supervises, and how.

A TOML file describes a supervised plant without Python code (instruments, model
functions, groups, twins, false-alarm targets): ``configs/thruster.toml``
is the DP thruster of the paper, ``configs/pump.toml`` a centrifugal pump, and
``dpfdi config init`` copies either for editing. Every table refuses unknown fields,
and the references between tables (a group's instruments and inputs, twins,
expressions) are checked when the file is read: a wrong configuration must fail on
the bench, in one line naming the file, the field and what was expected, never at sea.

>>> [group.name for group in default_config().system().groups]
['MVa', 'MVr', "MVa'", "MVr'"]
>>> THRUSTER.variables["shaft_speed"]  # the same system, read once
('n', 'n_r')
>>> PlantConfig.from_toml_text("[system]\\nname = 'x'\\nspeed = 1\\n", "plant.toml")
... # doctest: +ELLIPSIS
Traceback (most recent call last):
dpfdi.errors.ConfigError: plant.toml: system.speed: unknown field 'speed'; the allowed ...
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from dpfdi.configuration.files import (
    EXAMPLES,
    default_config,
    example_config,
    example_text,
    load_config,
)
from dpfdi.configuration.plant import PlantConfig
from dpfdi.configuration.sections import (
    AlarmSection,
    DetectionSection,
    FunctionSection,
    GroupSection,
    InstrumentSection,
    PrioritySection,
    SystemSection,
)

__all__ = [
    "EXAMPLES",
    "THRUSTER",
    "AlarmSection",
    "DetectionSection",
    "FunctionSection",
    "GroupSection",
    "InstrumentSection",
    "PlantConfig",
    "PrioritySection",
    "SystemSection",
    "default_config",
    "example_config",
    "example_text",
    "load_config",
]

if TYPE_CHECKING:
    from dpfdi.redundancy.system import System

    #: The DP thruster of the paper: ``configs/thruster.toml``'s system, read on first use.
    THRUSTER: System


def __getattr__(name: str) -> Any:
    if name == "THRUSTER":
        system = default_config().system()
        globals()["THRUSTER"] = system
        return system
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
