"""The isolability report for the default thruster and for the pump example."""

from __future__ import annotations

from dataclasses import replace

from dpfdi.cli_supervisor import supervised_system
from dpfdi.configuration import THRUSTER, default_config, example_config
from dpfdi.redundancy.system import Group
from dpfdi.rules.isolability import isolability


def report(system, sensors=()):  # type: ignore[no-untyped-def]
    return {entry.sensor: entry for entry in isolability(system, sensors)}


def test_every_instrument_of_the_default_thruster_is_isolable_but_the_set_point() -> None:
    entries = report(supervised_system(default_config()), ["sp_q"])
    for sensor in ("ia", "ia_r", "va", "va_r", "n", "n_r"):
        assert entries[sensor].detectable and entries[sensor].isolable, sensor
    assert entries["ia_r"].groups == ("MVa'",)
    assert "twin ia" in entries["ia_r"].reason
    assert not entries["sp_q"].detectable and not entries["sp_q"].isolable
    assert "common to MVa and MVa'" in entries["sp_q"].reason
    # The reason never says the groups read it and do not read it at once.
    assert "no group reads it" in entries["sp_q"].reason
    assert "read by both" not in entries["sp_q"].reason


def test_shared_and_twinless_instruments_of_the_pump() -> None:
    entries = report(supervised_system(example_config("pump")))
    assert entries["t1"].isolable and entries["t2"].isolable
    assert entries["q"].detectable and not entries["q"].group_isolable
    assert "P_hyd1, P_hyd2" in entries["q"].reason
    assert entries["i"].group_isolable and not entries["i"].isolable
    assert "no twin" in entries["i"].reason


def test_an_instrument_read_by_both_active_groups_is_detectable_only() -> None:
    groups = tuple(
        Group(g.name, g.function, dict(g.sensors)) for g in THRUSTER.groups
    )
    shared = replace(THRUSTER, groups=groups)
    # Pretend both active groups read the same voltage sensor: a shared input.
    shared = replace(shared, groups=(groups[0], groups[1],
                                     Group("MVa'", "active", {"current": "ia_r", "voltage": "va"}),
                                     groups[3]))
    entries = report(shared)
    assert entries["va"].detectable and not entries["va"].group_isolable
    assert entries["ia"].isolable


def test_with_fewer_than_three_groups_nothing_is_isolable() -> None:
    two = replace(THRUSTER, groups=THRUSTER.groups[:2])
    entries = report(two)
    assert all(e.detectable and not e.isolable for e in entries.values() if e.groups)
