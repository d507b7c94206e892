"""Which single sensor faults the configured groups can detect and isolate, and why not.

A fault of a sensor disturbs every group that reads it. Read by exactly one group
(of at least three), it gives that group's pattern in the rule matrix — the
group is isolated — and the device is then isolated when it is the group's only
device or when its twin can vouch for it. Read by several groups, the pattern
matches no single group: the fault is detected but not isolated. Read by none,
the rule matrix cannot see it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from dpfdi.redundancy.system import System

__all__ = ["SensorIsolability", "isolability"]


@dataclass(frozen=True)
class SensorIsolability:
    """What the diagnosis can say about a fault of one sensor."""

    sensor: str
    groups: tuple[str, ...]
    detectable: bool
    group_isolable: bool
    isolable: bool
    reason: str

    def to_dict(self) -> dict[str, object]:
        """JSON-ready representation."""
        return {
            "sensor": self.sensor,
            "groups": list(self.groups),
            "detectable": self.detectable,
            "group_isolable": self.group_isolable,
            "isolable": self.isolable,
            "reason": self.reason,
        }


def isolability(system: System, sensors: Sequence[str] = ()) -> list[SensorIsolability]:
    """Report every instrument the groups read, plus the extra ``sensors`` (e.g. ``sp_q``).

    >>> from dpfdi.configuration import THRUSTER
    >>> report = {r.sensor: r for r in isolability(THRUSTER, ["sp_q"])}
    >>> report["ia_r"].isolable, report["sp_q"].detectable
    (True, False)
    """
    names = list(system.instruments) + [s for s in sensors if s not in system.instruments]
    enough_groups = len(system.groups) >= 3
    report = []
    for sensor in names:
        readers = tuple(g for g in system.groups if sensor in g.devices)
        twin = system.twins.get(sensor)
        group_names = tuple(g.name for g in readers)
        if not readers:
            reason = system.notes.get(
                sensor, "no group reads it, so no consistency check depends on it"
            )
            if twin is not None:
                reason += f"; a disagreement with its twin {twin} cannot say which one is wrong"
            report.append(SensorIsolability(sensor, (), twin is not None, False, False, reason))
            continue
        if len(readers) > 1:
            reason = (
                f"read by {', '.join(group_names)}: a fault disturbs all of them at once, a "
                "pattern that matches no single faulty group"
            )
            report.append(SensorIsolability(sensor, group_names, True, False, False, reason))
            continue
        group = readers[0]
        if not enough_groups:
            reason = f"only {len(system.groups)} groups: a disagreement cannot say which is wrong"
            report.append(SensorIsolability(sensor, group_names, True, False, False, reason))
            continue
        others = [d for d in group.devices if d != sensor]
        if not others:
            reason = f"the only device of {group.name}, whose pattern in the matrix is unique"
            isolable = True
        elif twin is not None and twin not in group.devices:
            reason = f"the pattern of {group.name}, then the comparison with its twin {twin}"
            isolable = True
        else:
            reason = (
                f"{group.name} is isolated, but it also reads {', '.join(others)} and {sensor} "
                "has no twin to tell them apart"
            )
            isolable = False
        report.append(SensorIsolability(sensor, group_names, True, True, isolable, reason))
    return report
