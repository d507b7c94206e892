"""A supervised system: its model functions, the groups that evaluate them, the twins.

A group evaluates one model function on its own instruments (eq. (26)); each
instrument may have a twin, its redundant instrument. The DP thruster of the
paper is ``configs/thruster.toml`` (``dpfdi.configuration.THRUSTER``), as every
other plant is: a configuration file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from itertools import combinations

from dpfdi.redundancy.model_function import ModelFunction

__all__ = ["Group", "System"]


@dataclass(frozen=True)
class Group:
    """A model function evaluated on a set of instruments.

    Attributes
    ----------
    name : str
        Display name, e.g. ``"MVa'"``.
    function : str
        Name of the model function in :attr:`System.functions`.
    sensors : Mapping[str, str]
        Role of each input → the instrument (column) that provides it.
    """

    name: str
    function: str
    sensors: Mapping[str, str]

    @property
    def devices(self) -> tuple[str, ...]:
        """The instruments this group reads."""
        return tuple(self.sensors.values())


@dataclass(frozen=True)
class System:
    """Model functions, groups and twins of one supervised system.

    ``noise`` gives the noise of instruments that have no twin to estimate it from;
    ``notes`` explains, per instrument, why no group reads it; ``variables`` names
    each physical variable and the instruments that measure it (two for physical
    redundancy; a third one, read by no group, is a spare for reconfiguration);
    ``priors`` ties a parameter the data may not excite to another by a ratio
    (``name -> (other, ratio)``), used only when the data leave it undetermined;
    ``variation`` says how each parameter may vary in operation, ``name ->
    (adaptation, drift)`` relative to its value: the standard deviation of its change
    from the identified value to the operating condition (the on-line adaptation's
    prior), and of its drift over one tracking memory (see
    :class:`~dpfdi.supervisor.options.TrackingOptions`); ``quanta`` is each
    quantised instrument's resolution (its readings repeat: the freeze test knows);
    ``excitation`` says, per function, in the plant's words, what data identify it.

    >>> from dpfdi.configuration import THRUSTER
    >>> THRUSTER.parameter_names[0]
    'active.armature_resistance'
    >>> [g.name for g in THRUSTER.groups]
    ['MVa', 'MVr', "MVa'", "MVr'"]
    """

    name: str
    functions: Mapping[str, ModelFunction]
    groups: tuple[Group, ...]
    twins: Mapping[str, str] = field(default_factory=dict)
    noise: Mapping[str, float] = field(default_factory=dict)
    notes: Mapping[str, str] = field(default_factory=dict)
    variables: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    priors: Mapping[str, tuple[str, float]] = field(default_factory=dict)
    variation: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    quanta: Mapping[str, float] = field(default_factory=dict)
    excitation: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [g.name for g in self.groups]
        if len(set(names)) != len(names):
            raise ValueError("group names must be unique")
        for group in self.groups:
            if group.function not in self.functions:
                raise ValueError(f"group {group.name!r}: unknown function {group.function!r}")
            roles = set(self.functions[group.function].roles)
            if set(group.sensors) != roles:
                raise ValueError(
                    f"group {group.name!r}: function {group.function!r} needs the inputs "
                    f"{', '.join(sorted(roles))}, got {', '.join(sorted(group.sensors))}"
                )

    @cached_property
    def parameter_names(self) -> tuple[str, ...]:
        """Qualified ``function.parameter`` names, in the order of the full ``theta``."""
        return tuple(
            f"{name}.{parameter}"
            for name, function in self.functions.items()
            for parameter in function.parameters
        )

    def parameter_slice(self, function: str) -> slice:
        """Where a function's parameters sit in the full ``theta``."""
        return self._slices[function]

    @cached_property
    def _slices(self) -> dict[str, slice]:
        slices, start = {}, 0
        for name, candidate in self.functions.items():
            slices[name] = slice(start, start + len(candidate.parameters))
            start += len(candidate.parameters)
        return slices

    @cached_property
    def instruments(self) -> tuple[str, ...]:
        """Every instrument a group reads, in order of first use, then the spares."""
        seen: dict[str, None] = {}
        for group in self.groups:
            for device in group.devices:
                seen.setdefault(device, None)
        for sensors in self.variables.values():
            for device in sensors:
                seen.setdefault(device, None)
        return tuple(seen)

    @cached_property
    def stacks(self) -> tuple[tuple[str, tuple[int, ...]], ...]:
        """Each function with the groups evaluated in one call: all of its groups when it
        :attr:`~dpfdi.redundancy.model_function.ModelFunction.stacks`, else one by one."""
        out: dict[str, list[int]] = {}
        alone: list[tuple[str, tuple[int, ...]]] = []
        for k, group in enumerate(self.groups):
            if self.functions[group.function].stacks:
                out.setdefault(group.function, []).append(k)
            else:
                alone.append((group.function, (k,)))
        return tuple((name, tuple(members)) for name, members in out.items()) + tuple(alone)

    @cached_property
    def sharing_pairs(self) -> tuple[tuple[int, int], ...]:
        """The pairs of groups (by index, in order) that read a common instrument."""
        return tuple((i, j) for i, j in combinations(range(len(self.groups)), 2)
                     if set(self.groups[i].devices) & set(self.groups[j].devices))

    def variable_of(self, device: str) -> str | None:
        """The physical variable an instrument measures (``None`` if not declared)."""
        return next((name for name, sensors in self.variables.items() if device in sensors), None)

    def spare_for(self, device: str, excluded: frozenset[str] = frozenset()) -> str | None:
        """A sensor of the same variable that no group reads and that is not excluded."""
        variable = self.variable_of(device)
        if variable is None:
            return None
        read = {d for g in self.groups for d in g.devices}
        spares = [s for s in self.variables[variable] if s not in read and s not in excluded]
        return spares[0] if spares else None

    def substitute(self, device: str, spare: str) -> System:
        """The same system with ``spare`` read in place of ``device`` (reconfiguration)."""
        groups = tuple(
            Group(g.name, g.function,
                  {role: (spare if d == device else d) for role, d in g.sensors.items()})
            for g in self.groups
        )
        variables = {
            name: tuple(s for s in sensors if s != device)
            for name, sensors in self.variables.items()
        }
        twins = {d: t for d, t in self.twins.items() if device not in (d, t)}
        partner = self.twins.get(device)
        if partner is not None and partner != spare:
            twins.setdefault(spare, partner)
            twins.setdefault(partner, spare)
        return replace(self, groups=groups, variables=variables, twins=twins)

    def twin_group(self, group: Group) -> Group | None:
        """The group of the same function whose instruments are the twins of ``group``'s."""
        wanted = {role: self.twins.get(device) for role, device in group.sensors.items()}
        for other in self.groups:
            if other is not group and other.function == group.function:
                if dict(other.sensors) == wanted:
                    return other
        return None
