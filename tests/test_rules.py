"""The rule-base matrix deduction is general and never forces a pattern onto a group."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dpfdi.rules import expected_pattern, faulty_group, is_healthy

TABLE_II = [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]


def test_table_ii_points_at_the_third_group() -> None:
    assert faulty_group(TABLE_II) == 2
    assert expected_pattern(4, 2).tolist() == TABLE_II


@pytest.mark.parametrize("groups", [3, 4, 5, 6, 8])
def test_every_single_group_pattern_is_recognised(groups: int) -> None:
    for g in range(groups):
        assert faulty_group(expected_pattern(groups, g)) == g


def test_healthy_matrix_has_no_faulty_group() -> None:
    ones = np.ones((4, 4), dtype=int)
    assert is_healthy(ones) and faulty_group(ones) is None


def test_no_other_symmetric_pattern_of_four_groups_is_forced_onto_a_group() -> None:
    pairs = list(itertools.combinations(range(4), 2))
    matched = 0
    for values in itertools.product((0, 1), repeat=len(pairs)):
        m = np.ones((4, 4), dtype=int)
        for (i, j), v in zip(pairs, values, strict=True):
            m[i, j] = m[j, i] = v
        g = faulty_group(m)
        if g is not None:
            matched += 1
            assert np.array_equal(m, expected_pattern(4, g))
    assert matched == 4  # exactly the four single-group patterns, out of 64


def test_two_groups_cannot_be_isolated() -> None:
    with pytest.raises(ValueError, match="at least 3"):
        faulty_group([[1, 0], [0, 1]])


def test_matrix_must_be_square() -> None:
    with pytest.raises(ValueError, match="square"):
        faulty_group(np.ones((3, 4)))


def test_a_device_is_not_blamed_for_model_checks_that_failed_well_before_it() -> None:
    from dpfdi.configuration import THRUSTER
    from dpfdi.rules.decision import decide

    pattern = expected_pattern(4, 3)  # MVr' disagrees with everything
    pairs = [frozenset({"n", "n_r"})]
    fresh = decide(THRUSTER, pattern, pairs, [], matrix_since=131.0,
                   device_since={"n": 130.0, "n_r": 130.0})
    assert (fresh.status, fresh.device) == ("isolated", "n_r")
    stale = decide(THRUSTER, pattern, pairs, [], matrix_since=100.0,
                   device_since={"n": 130.0, "n_r": 130.0})
    assert stale.status == "ambiguous" and stale.device is None
    assert "before n_r disagreed" in stale.reason
