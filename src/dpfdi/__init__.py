"""dpfdi: sensor fault detection and isolation for dynamic-positioning thrusters.

The method is that of Ferreiro, Haro & Calvo, "On sensor FDI by functional and
physical redundancy applied to DP systems": two model-based functions estimate the
same mechanical quantity from the drive's electrical side (MVa) and from the
shaft/propeller side (MVr); evaluated again on the redundant instruments they give
MVa' and MVr'. A square rule-base matrix of pairwise consistency checks finds the
faulty group and a comparison with the twin instruments finds the faulty device.

The public API is imported on first use, so ``import dpfdi`` loads neither numpy,
scipy nor pandas: :func:`load_config`, :func:`simulate`, :func:`identify`,
:func:`diagnose`, :class:`Supervisor` (``Supervisor.from_config(config, model)``,
then ``update(t, reading)`` per sample), :class:`Fleet`, :class:`Store`, and the
types they return. The attribute ``dpfdi.identify`` is the function; the package
of the same name is reached by ``from dpfdi.identify.model import ...``.

>>> import dpfdi
>>> dpfdi.load_config().plant.name
'DP thruster'
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Where each public name is defined.
_EXPORTS = {
    "load_config": "dpfdi.api",
    "simulate": "dpfdi.api",
    "identify": "dpfdi.api",
    "diagnose": "dpfdi.api",
    "PlantConfig": "dpfdi.configuration.plant",
    "IdentifiedModel": "dpfdi.identify.model",
    "Diagnosis": "dpfdi.diagnosis",
    "Supervisor": "dpfdi.supervisor.scheduler",
    "Fleet": "dpfdi.supervisor.fleet",
    "Event": "dpfdi.supervisor.events",
    "Store": "dpfdi.store.sqlite",
    "DpfdiError": "dpfdi.errors",
    "ConfigError": "dpfdi.errors",
    "InputDataError": "dpfdi.errors",
    "ModelFileError": "dpfdi.errors",
}

__all__ = [
    "ConfigError",
    "Diagnosis",
    "DpfdiError",
    "Event",
    "Fleet",
    "IdentifiedModel",
    "InputDataError",
    "ModelFileError",
    "PlantConfig",
    "Store",
    "Supervisor",
    "__version__",
    "diagnose",
    "identify",
    "load_config",
    "simulate",
]

if TYPE_CHECKING:
    from dpfdi.api import diagnose, identify, load_config, simulate
    from dpfdi.configuration.plant import PlantConfig
    from dpfdi.diagnosis import Diagnosis
    from dpfdi.errors import ConfigError, DpfdiError, InputDataError, ModelFileError
    from dpfdi.identify.model import IdentifiedModel
    from dpfdi.store.sqlite import Store
    from dpfdi.supervisor.events import Event
    from dpfdi.supervisor.fleet import Fleet
    from dpfdi.supervisor.scheduler import Supervisor


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'dpfdi' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


class _Package(types.ModuleType):
    """The ``dpfdi`` module: the import system does not replace a public function by
    the subpackage of the same name (``dpfdi.identify``)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name, "").startswith("dpfdi.api"):
            current = self.__dict__.get(name)
            if current is None or isinstance(current, types.ModuleType):
                self.__dict__.pop(name, None)  # resolved again by __getattr__
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
