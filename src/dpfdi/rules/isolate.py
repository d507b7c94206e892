"""Deduce the faulty group from the rule matrix, and the faulty device from the twins.

A single faulty group g disagrees with every other group and the others agree
among themselves: row and column g are 0 off the diagonal, every other entry is
1 (Table II, for g = MVa'). The deduction is general for any number of groups
≥ 3; with two groups a disagreement cannot say which one is wrong.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dpfdi.redundancy.system import System

__all__ = ["expected_pattern", "faulty_group", "groups_disagree", "is_healthy"]


def expected_pattern(groups: int, faulty: int) -> NDArray[np.int8]:
    """The matrix a single fault in group ``faulty`` produces.

    >>> expected_pattern(4, 2)
    array([[1, 1, 0, 1],
           [1, 1, 0, 1],
           [0, 0, 1, 0],
           [1, 1, 0, 1]], dtype=int8)
    """
    pattern = np.ones((groups, groups), dtype=np.int8)
    pattern[faulty, :] = 0
    pattern[:, faulty] = 0
    pattern[faulty, faulty] = 1
    return pattern


def is_healthy(matrix: ArrayLike) -> bool:
    """True when every check is consistent."""
    return bool(np.all(np.asarray(matrix) == 1))


def faulty_group(matrix: ArrayLike) -> int | None:
    """Index of the one group whose single fault explains ``matrix``, else ``None``.

    ``None`` is returned for a healthy matrix and for any pattern that no single
    faulty group produces — such a pattern is never forced onto a group.

    >>> table_2 = [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]
    >>> faulty_group(table_2)
    2
    >>> faulty_group([[1, 0, 0, 1], [0, 1, 1, 0], [0, 1, 1, 0], [1, 0, 0, 1]]) is None
    True
    """
    m = np.asarray(matrix, dtype=np.int8)
    groups = m.shape[0]
    if m.shape != (groups, groups):
        raise ValueError(f"the rule matrix must be square, got shape {m.shape}")
    if groups < 3:
        raise ValueError("isolating a faulty group needs at least 3 groups")
    for g in range(groups):
        if np.array_equal(m, expected_pattern(groups, g)):
            return g
    return None


def group_names_pattern(names: Sequence[str], faulty: str) -> list[list[int]]:
    """:func:`expected_pattern` addressed by group names (for documentation and tests)."""
    return expected_pattern(len(names), list(names).index(faulty)).astype(int).tolist()


def groups_disagree(matrix: ArrayLike, system: System) -> bool:
    """Whether two groups of the same function are inconsistent in the rule ``matrix``.

    Groups of one function on twin instruments agree whatever the plant does, so
    their disagreement points at a sensor: use it as ``sensor_fault_suspected``
    (with the twin comparisons of the instruments). A plant change makes only
    groups of different functions disagree with the reference model.

    >>> from dpfdi.configuration import THRUSTER
    >>> groups_disagree([[1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 1]], THRUSTER)
    False
    >>> groups_disagree([[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]], THRUSTER)
    True
    """
    m = np.asarray(matrix)
    groups = system.groups
    return any(
        m[i, j] == 0
        for i in range(len(groups))
        for j in range(i + 1, len(groups))
        if groups[i].function == groups[j].function
    )
