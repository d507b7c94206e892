"""The twin sets of a system and the rule matrix written from their attribution.

Under an unmeasured load (:mod:`dpfdi.rules.attribution`) a system of two functions
whose every group has a twin group is watched as *twin sets* — ``(MVa, MVa')`` and
``(MVr, MVr')`` for the thruster — each attributed against the other function's set.
These helpers give that structure, and the rule matrix the twins and the attribution
imply, to the batch diagnosis and the on-line monitor alike.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dpfdi.rules.attribution import Attribution

if TYPE_CHECKING:
    from dpfdi.redundancy.system import System

__all__ = [
    "attributed_matrix",
    "attribution_block",
    "references",
    "sets_with_disagreeing_twins",
    "twin_sets",
]


def attribution_block(sample_rate: float) -> int:
    """Samples per block of the attribution: one second's worth.

    >>> attribution_block(10.0)
    10
    """
    return max(1, int(round(sample_rate)))


def twin_sets(system: System) -> list[tuple[int, int]] | None:
    """The pairs of twin groups ``(g, g')`` of a system whose every group has a twin
    group and that has exactly two functions — the structure the attribution needs —
    or None.

    >>> from dpfdi.configuration import THRUSTER
    >>> twin_sets(THRUSTER)
    [(0, 2), (1, 3)]
    """
    if len({g.function for g in system.groups}) != 2:
        return None
    sets: list[tuple[int, int]] = []
    for index, group in enumerate(system.groups):
        twin = system.twin_group(group)
        if twin is None:
            return None
        other = system.groups.index(twin)
        if index < other:
            sets.append((index, other))
    return sets


def references(system: System, sets: list[tuple[int, int]]) -> dict[int, tuple[int, int]]:
    """For each twin set (by its first group), the twin set of the other function."""
    out = {}
    for first, _ in sets:
        function = system.groups[first].function
        out[first] = next(pair for pair in sets if system.groups[pair[0]].function != function)
    return out


def attributed_matrix(
    groups: int,
    sets: list[tuple[int, int]],
    parted: Collection[int],
    verdicts: Mapping[int, Attribution],
) -> NDArray[np.int8]:
    """The rule matrix under an unmeasured load.

    A twin set whose groups disagree (``parted``, by its first group) has its twin
    entry at 0; when its attribution chose a group, that group's entries with the
    other function's groups are 0 too. Entries between different functions are
    otherwise 1: their residual carries the load, which no sensor explains.

    >>> from dpfdi.configuration import THRUSTER
    >>> attributed_matrix(4, [(0, 2), (1, 3)], [0], {0: Attribution("second")}).tolist()
    [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]
    """
    matrix = np.ones((groups, groups), dtype=np.int8)
    for first, second in sets:
        if first not in parted:
            continue
        matrix[first, second] = matrix[second, first] = 0
        verdict = verdicts.get(first)
        if verdict is None or not verdict.decided:
            continue
        faulty = first if verdict.verdict == "first" else second
        for other_first, other_second in sets:
            if (other_first, other_second) == (first, second):
                continue
            for other in (other_first, other_second):
                matrix[faulty, other] = matrix[other, faulty] = 0
    return matrix


def sets_with_disagreeing_twins(
    system: System, sets: list[tuple[int, int]], pairs: Collection[frozenset[str]]
) -> set[int]:
    """The twin sets (by first group) in which some device disagrees with its twin.

    The unmeasured load never parts twins, so devices disagreeing in two sets are two
    faults: no single device explains them.

    >>> from dpfdi.configuration import THRUSTER
    >>> sorted(sets_with_disagreeing_twins(
    ...     THRUSTER, [(0, 2), (1, 3)], [frozenset({"ia", "ia_r"}), frozenset({"n", "n_r"})]))
    [0, 1]
    """
    out = set()
    for first, second in sets:
        members = set(system.groups[first].devices) | set(system.groups[second].devices)
        if any(pair & members for pair in pairs):
            out.add(first)
    return out
