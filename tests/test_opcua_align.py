"""Alignment of timestamped OPC UA readings to the model's sample times."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from dpfdi.configuration.opcua import OpcUaSection
from dpfdi.opcua.align import Aligner, Reading

PERIOD = 0.1
STALENESS = 0.35
NAMES = ("a", "b", "c")


def test_a_complete_sample_is_emitted_as_soon_as_every_instrument_has_reported() -> None:
    aligner = Aligner(NAMES, PERIOD, STALENESS)
    assert aligner.push([Reading("a", 1.0, 5.0), Reading("b", 2.0, 5.0)]) == []
    assert aligner.push([Reading("c", 3.0, 5.0)]) == [(5.0, {"a": 1.0, "b": 2.0, "c": 3.0})]


def test_bad_status_is_no_reading_and_a_held_value_expires_after_the_staleness_limit() -> None:
    aligner = Aligner(NAMES, PERIOD, STALENESS)
    out = aligner.push([Reading("a", 1.0, 5.0), Reading("b", 2.0, 5.0, good=False),
                        Reading("c", 3.0, 5.0)])
    assert math.isnan(out[0][1]["b"])
    held = []
    for k in range(1, 6):  # c stops reporting at 5.0 s
        t = 5.0 + k * PERIOD
        held += aligner.push([Reading("a", 1.0, t), Reading("b", 2.0, t)])
    # c is held at 5.1, 5.2, 5.3 (0.3 s <= 0.35 s), no reading from 5.4 on.
    assert [s[1]["c"] for s in held[:3]] == [3.0, 3.0, 3.0]
    assert math.isnan(held[3][1]["c"])


def test_a_server_grouping_its_notifications_by_item_gives_the_same_samples() -> None:
    readings = [Reading(n, float(k), 10.0 + k * PERIOD) for k in range(20) for n in NAMES]
    interleaved = Aligner(NAMES, PERIOD, STALENESS).push(readings)
    grouped = Aligner(NAMES, PERIOD, STALENESS).push(
        sorted(readings, key=lambda r: r.instrument))
    assert grouped == interleaved
    assert len(interleaved) == 20
    assert all(values == {"a": float(k), "b": float(k), "c": float(k)}
               for k, (_, values) in enumerate(interleaved))


readings_strategy = st.lists(
    st.tuples(st.sampled_from(NAMES), st.integers(0, 200), st.floats(-0.049, 0.049),
              st.booleans(), st.floats(-1e6, 1e6)),
    max_size=120,
)


@settings(max_examples=150, deadline=None)
@given(batches=st.lists(readings_strategy, max_size=6))
def test_every_emitted_value_is_a_good_reading_no_older_than_the_staleness_limit(
    batches: list[list[tuple[str, int, float, bool, float]]],
) -> None:
    aligner = Aligner(NAMES, PERIOD, STALENESS)
    seen: list[Reading] = []
    times: list[float] = []
    for batch in batches:
        readings = [Reading(n, value, 10.0 + k * PERIOD + jitter, good)
                    for n, k, jitter, good, value in batch]
        seen += readings
        for time, values in aligner.push(readings):
            times.append(time)
            assert set(values) == set(NAMES)
            for name, value in values.items():
                if math.isnan(value):
                    continue
                assert any(r.instrument == name and r.good and r.value == value
                           and time - STALENESS - 1e-6 <= r.timestamp < time + PERIOD / 2 + 1e-6
                           for r in seen)
    assert times == sorted(set(times))  # strictly increasing, never made up twice


def test_the_nodes_of_the_instruments_come_from_the_template_and_the_overrides() -> None:
    section = OpcUaSection(node_template="ns=2;s={thruster}.{instrument}",
                           nodes={"T2.n": "/2:Vessel/2:T2/2:n"}, security_policy="None",
                           security_mode="None", anonymous=True)
    assert section.node("T1", "ia", "ia") == "ns=2;s=T1.ia"
    assert section.node("T2", "n", "n") == "/2:Vessel/2:T2/2:n"
