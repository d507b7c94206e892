"""From the evidence at one instant to a verdict: the isolation rule shared by the batch
diagnosis and the on-line supervisor.

Evidence is the latched rule matrix, the twin pairs that disagree and the devices
that froze. A single group's pattern plus exactly one of its devices disagreeing
with its twin (or frozen, or being the group's only device with no twin) — and no
disagreement elsewhere — isolates that device. Several disagreeing devices in the
group is "ambiguous". Anything else is undecided: the caller waits for more
evidence, up to its horizon, and then reports "ambiguous".
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dpfdi.enums import Status, member
from dpfdi.redundancy.system import System
from dpfdi.rules.isolate import faulty_group

__all__ = ["Decision", "decide"]


@dataclass(frozen=True)
class Decision:
    """``status``: ``"healthy"``, ``"undecided"``, ``"isolated"`` or ``"ambiguous"``."""

    status: str
    group: int | None = None
    device: str | None = None
    candidates: tuple[str, ...] = ()
    reason: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.status, Status):
            object.__setattr__(self, "status", member(Status, self.status, "Decision.status"))


#: A device is not blamed for model checks that failed this long before its own evidence [s].
LEAD = 10.0


def decide(
    system: System,
    matrix: ArrayLike,
    disagreeing_pairs: Collection[frozenset[str]],
    frozen: Collection[str],
    *,
    matrix_since: float | None = None,
    device_since: Mapping[str, float] | None = None,
) -> Decision:
    """Apply the isolation rule to the evidence at one instant.

    ``matrix_since`` (the first model-check alarm) and ``device_since`` (each device's
    first disagreement with its twin, or freeze) guard against blaming a device for
    model checks that failed well before it did.

    >>> from dpfdi.configuration import THRUSTER
    >>> table_2 = [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]
    >>> decide(THRUSTER, table_2, [frozenset({"ia", "ia_r"})], []).device
    'ia_r'
    >>> decide(THRUSTER, table_2, [], []).status
    'undecided'
    """
    m = np.asarray(matrix)
    frozen = set(frozen)
    moved = {d for pair in disagreeing_pairs for d in pair} | frozen
    if np.all(m == 1) and not moved:
        return Decision("healthy")
    if np.all(m == 1):
        if len(frozen) == 1 and not disagreeing_pairs:
            device = next(iter(frozen))
            g = next((k for k, grp in enumerate(system.groups) if device in grp.devices), None)
            return Decision("isolated", g, device, (device,), f"{device} froze")
        return Decision("undecided", reason="twins disagree; the matrix does not yet say which")
    g = faulty_group(m)
    if g is None:
        return Decision("undecided", reason="the rule matrix matches no single faulty group")
    group = system.groups[g]
    inside = set(group.devices)
    candidates = [d for d in group.devices if d in moved]
    if not candidates and len(group.devices) == 1 and group.devices[0] not in system.twins:
        candidates = list(group.devices)
    explained = all(pair & inside for pair in disagreeing_pairs) and frozen <= inside
    if len(candidates) == 1 and explained:
        device = candidates[0]
        own = (device_since or {}).get(device)
        if matrix_since is not None and own is not None and matrix_since < own - LEAD:
            return Decision(
                "ambiguous", g, None, tuple(sorted(inside)),
                f"the model checks of {group.name} failed at t = {matrix_since:.1f} s, before "
                f"{device} disagreed with its twin at t = {own:.1f} s: a change of the plant "
                "or of the model, not only this device",
            )
        how = "froze" if device in frozen else "disagrees with its twin"
        return Decision(
            "isolated", g, device, (device,),
            f"{group.name} disagrees with every other group while the others agree, and of "
            f"its devices only {device} {how}",
        )
    if len(candidates) > 1:
        return Decision(
            "ambiguous", g, None, tuple(candidates),
            f"{group.name} is inconsistent and several of its devices disagree with their "
            f"twins: {', '.join(candidates)}",
        )
    return Decision("undecided", g, reason=f"{group.name} is inconsistent; waiting for its devices")


def twin_pairs(twins: Mapping[str, str], devices: Collection[str]) -> list[frozenset[str]]:
    """The distinct twin pairs among ``devices``."""
    return sorted({frozenset((d, twins[d])) for d in devices if d in twins}, key=sorted)
