"""The ISA-18.2 alarm list follows its state machine exactly and refuses invalid operations."""

from __future__ import annotations

import json
from collections.abc import Callable

import pytest

from dpfdi.errors import DpfdiError
from dpfdi.supervisor import (
    Alarm,
    AlarmError,
    AlarmManager,
    AlarmState,
    AlarmTransition,
    Priority,
)
from dpfdi.supervisor.alarms import LONGEST_SHELF

KEY = "T1/ia_r/sensor-fault"
OPERATOR = "dpo"
SHELF_END = 100.0

NORMAL = AlarmState.NORMAL
UNACKNOWLEDGED = AlarmState.UNACKNOWLEDGED
ACKNOWLEDGED = AlarmState.ACKNOWLEDGED
RETURNED = AlarmState.RETURNED_UNACKNOWLEDGED
SHELVED = AlarmState.SHELVED
SUPPRESSED = AlarmState.SUPPRESSED
OUT_OF_SERVICE = AlarmState.OUT_OF_SERVICE


def raise_alarm(
    manager: AlarmManager, time: float, key: str = KEY, message: str = "ia_r disagrees"
) -> list[AlarmTransition]:
    return manager.activate(key, time=time, source="T1", sensor="ia_r", kind="sensor-fault",
                            priority=Priority.HIGH, message=message)


def reach(state: AlarmState, active: bool) -> AlarmManager:
    """A manager whose only alarm (id 1) is in ``state`` with its condition ``active``."""
    manager = AlarmManager()
    raise_alarm(manager, 0.0)
    if not active:
        manager.clear(KEY, time=1.0, reason="agrees again")
        if state is not RETURNED:
            manager.acknowledge(1, operator=OPERATOR, time=2.0)
    if state is ACKNOWLEDGED:
        manager.acknowledge(1, operator=OPERATOR, time=3.0)
    elif state is SHELVED:
        manager.shelve(1, operator=OPERATOR, time=3.0, until=SHELF_END)
    elif state is SUPPRESSED:
        manager.suppress(KEY, time=3.0, reason="thruster stopped")
    elif state is OUT_OF_SERVICE:
        manager.remove_from_service(1, operator=OPERATOR, time=3.0)
    alarm = manager.get(1)
    assert (alarm.state, alarm.active) == (state, active)
    return manager


Operation = Callable[[AlarmManager], list[AlarmTransition]]

OPERATIONS: dict[str, tuple[Operation, str | None]] = {
    "activate": (lambda manager: raise_alarm(manager, 10.0), None),
    "clear": (lambda manager: manager.clear(KEY, time=10.0, reason="agrees again"), None),
    "acknowledge": (lambda manager: manager.acknowledge(1, operator=OPERATOR, time=10.0), OPERATOR),
    "shelve": (
        lambda manager: manager.shelve(1, operator=OPERATOR, time=10.0, until=60.0), OPERATOR
    ),
    "unshelve": (lambda manager: manager.unshelve(1, operator=OPERATOR, time=10.0), OPERATOR),
    "shelf expires": (lambda manager: manager.tick(SHELF_END), None),
    "suppress": (lambda manager: manager.suppress(KEY, time=10.0, reason="stopped"), None),
    "unsuppress": (lambda manager: manager.unsuppress(KEY, time=10.0, reason="running"), None),
    "remove from service": (
        lambda manager: manager.remove_from_service(1, operator=OPERATOR, time=10.0), OPERATOR
    ),
    "return to service": (
        lambda manager: manager.return_to_service(1, operator=OPERATOR, time=10.0), OPERATOR
    ),
}

# (state, condition active, operation, state after, condition active after, a transition?)
TRANSITIONS = [
    (NORMAL, False, "activate", UNACKNOWLEDGED, True, True),
    (RETURNED, False, "activate", UNACKNOWLEDGED, True, True),
    (UNACKNOWLEDGED, True, "activate", UNACKNOWLEDGED, True, False),
    (ACKNOWLEDGED, True, "activate", ACKNOWLEDGED, True, False),
    (SHELVED, False, "activate", SHELVED, True, False),
    (SUPPRESSED, False, "activate", SUPPRESSED, True, False),
    (OUT_OF_SERVICE, False, "activate", OUT_OF_SERVICE, True, False),
    (UNACKNOWLEDGED, True, "clear", RETURNED, False, True),
    (ACKNOWLEDGED, True, "clear", NORMAL, False, True),
    (NORMAL, False, "clear", NORMAL, False, False),
    (RETURNED, False, "clear", RETURNED, False, False),
    (SHELVED, True, "clear", SHELVED, False, False),
    (SUPPRESSED, True, "clear", SUPPRESSED, False, False),
    (OUT_OF_SERVICE, True, "clear", OUT_OF_SERVICE, False, False),
    (UNACKNOWLEDGED, True, "acknowledge", ACKNOWLEDGED, True, True),
    (RETURNED, False, "acknowledge", NORMAL, False, True),
    (NORMAL, False, "shelve", SHELVED, False, True),
    (UNACKNOWLEDGED, True, "shelve", SHELVED, True, True),
    (ACKNOWLEDGED, True, "shelve", SHELVED, True, True),
    (RETURNED, False, "shelve", SHELVED, False, True),
    (SUPPRESSED, True, "shelve", SHELVED, True, True),
    (SHELVED, True, "unshelve", UNACKNOWLEDGED, True, True),
    (SHELVED, False, "unshelve", NORMAL, False, True),
    (SHELVED, True, "shelf expires", UNACKNOWLEDGED, True, True),
    (SHELVED, False, "shelf expires", NORMAL, False, True),
    (NORMAL, False, "suppress", SUPPRESSED, False, True),
    (UNACKNOWLEDGED, True, "suppress", SUPPRESSED, True, True),
    (ACKNOWLEDGED, True, "suppress", SUPPRESSED, True, True),
    (RETURNED, False, "suppress", SUPPRESSED, False, True),
    (SHELVED, True, "suppress", SUPPRESSED, True, True),
    (SUPPRESSED, True, "suppress", SUPPRESSED, True, False),
    (OUT_OF_SERVICE, True, "suppress", OUT_OF_SERVICE, True, False),
    (SUPPRESSED, True, "unsuppress", UNACKNOWLEDGED, True, True),
    (SUPPRESSED, False, "unsuppress", NORMAL, False, True),
    (UNACKNOWLEDGED, True, "unsuppress", UNACKNOWLEDGED, True, False),
    (NORMAL, False, "remove from service", OUT_OF_SERVICE, False, True),
    (UNACKNOWLEDGED, True, "remove from service", OUT_OF_SERVICE, True, True),
    (ACKNOWLEDGED, True, "remove from service", OUT_OF_SERVICE, True, True),
    (RETURNED, False, "remove from service", OUT_OF_SERVICE, False, True),
    (SHELVED, True, "remove from service", OUT_OF_SERVICE, True, True),
    (SUPPRESSED, False, "remove from service", OUT_OF_SERVICE, False, True),
    (OUT_OF_SERVICE, True, "return to service", UNACKNOWLEDGED, True, True),
    (OUT_OF_SERVICE, False, "return to service", NORMAL, False, True),
]


@pytest.mark.parametrize(("start", "active", "operation", "end", "active_after", "moves"),
                         TRANSITIONS)
def test_every_transition_of_the_state_machine(
    start: AlarmState, active: bool, operation: str, end: AlarmState, active_after: bool,
    moves: bool,
) -> None:
    manager = reach(start, active)
    call, operator = OPERATIONS[operation]
    transitions = call(manager)
    alarm = manager.get(1)
    assert (alarm.state, alarm.active) == (end, active_after)
    if moves:
        (transition,) = transitions
        assert (transition.alarm_id, transition.key) == (1, KEY)
        assert (transition.from_state, transition.to_state) == (start, end)
        assert transition.operator == operator
        assert transition.time == alarm.updated_at
    else:
        assert transitions == []
    assert (alarm.shelved_until is not None) == (end is SHELVED)
    assert manager.alarms() == [alarm]


def test_every_state_is_reached_and_left() -> None:
    assert {row[0] for row in TRANSITIONS} == set(AlarmState)
    assert {row[3] for row in TRANSITIONS} == set(AlarmState)
    assert {row[2] for row in TRANSITIONS} == set(OPERATIONS)


@pytest.mark.parametrize(("start", "active", "operation", "problem"), [
    (NORMAL, False, "acknowledge", "is not in alarm"),
    (ACKNOWLEDGED, True, "acknowledge", "is already acknowledged"),
    (SHELVED, True, "acknowledge", "is shelved and cannot be acknowledged"),
    (SUPPRESSED, True, "acknowledge", "is suppressed and cannot be acknowledged"),
    (OUT_OF_SERVICE, True, "acknowledge", "is out-of-service and cannot be acknowledged"),
    (SHELVED, True, "shelve", "is already shelved until 100 s"),
    (OUT_OF_SERVICE, True, "shelve", "is out of service; return it to service first"),
    (UNACKNOWLEDGED, True, "unshelve", "is not shelved: it is active-unacknowledged"),
    (OUT_OF_SERVICE, False, "remove from service", "is already out of service"),
    (NORMAL, False, "return to service", "is not out-of-service: it is normal"),
])
def test_invalid_operator_actions_are_refused_and_change_nothing(
    start: AlarmState, active: bool, operation: str, problem: str
) -> None:
    manager = reach(start, active)
    before = manager.get_state()
    with pytest.raises(AlarmError, match=f"^alarm 1 \\({KEY}\\) {problem}"):
        OPERATIONS[operation][0](manager)
    assert manager.get_state() == before


def test_unknown_alarms_empty_names_and_bad_values_are_refused() -> None:
    manager = reach(UNACKNOWLEDGED, True)
    with pytest.raises(AlarmError, match="no alarm with id 7"):
        manager.acknowledge(7, operator=OPERATOR, time=1.0)
    with pytest.raises(AlarmError, match="no alarm with id 7"):
        manager.get(7)
    with pytest.raises(AlarmError, match="no alarm with key 'T9/comms'"):
        manager.suppress("T9/comms", time=1.0, reason="stopped")
    with pytest.raises(AlarmError, match="no alarm with key 'T9/comms'"):
        manager.unsuppress("T9/comms", time=1.0, reason="running")
    for operator in ("", "   "):
        with pytest.raises(AlarmError, match="operator's name"):
            manager.acknowledge(1, operator=operator, time=1.0)
    with pytest.raises(AlarmError, match="a shelf until 5 s ends before 10 s"):
        manager.shelve(1, operator=OPERATOR, time=10.0, until=5.0)
    with pytest.raises(AlarmError, match="priority 'urgent' is not one of high, medium, low"):
        manager.activate("T1/comms", time=1.0, source="T1", sensor=None, kind="communication-loss",
                         priority="urgent", message="no data")  # type: ignore[arg-type]
    with pytest.raises(AlarmError, match="key must not be empty"):
        raise_alarm(manager, 1.0, key="")
    assert [alarm.key for alarm in manager.alarms()] == [KEY]
    assert manager.get(1).state is UNACKNOWLEDGED
    assert manager.clear("T9/comms", time=1.0, reason="never raised") == []
    assert manager.by_key("T9/comms") is None
    assert issubclass(AlarmError, DpfdiError) and issubclass(AlarmError, ValueError)


def test_acknowledgement_and_reactivation_are_recorded() -> None:
    manager = AlarmManager()
    raise_alarm(manager, 5.0)
    manager.acknowledge(1, operator=" dpo ", time=7.0, comment="checking the twin")
    alarm = manager.get(1)
    assert (alarm.acknowledged_by, alarm.acknowledged_at, alarm.raised_at) == ("dpo", 7.0, 5.0)
    assert raise_alarm(manager, 8.0, message="ia_r still disagrees") == []
    assert (manager.get(1).message, manager.get(1).updated_at) == ("ia_r still disagrees", 8.0)
    assert manager.get(1).raised_at == 5.0
    (cleared,) = manager.clear(KEY, time=9.0, reason="agrees again")
    assert (cleared.reason, cleared.operator) == ("agrees again", None)
    (again,) = raise_alarm(manager, 20.0)
    alarm = manager.get(1)
    assert (again.from_state, again.to_state) == (NORMAL, UNACKNOWLEDGED)
    assert (alarm.raised_at, alarm.acknowledged_by, alarm.acknowledged_at) == (20.0, None, None)
    (acknowledged,) = manager.acknowledge(1, operator=OPERATOR, time=21.0, comment="seen")
    assert (acknowledged.reason, acknowledged.operator) == ("seen", OPERATOR)


def test_a_shelf_expires_at_its_end_and_follows_the_condition_meanwhile() -> None:
    manager = AlarmManager()
    for time, key in enumerate(["T1/a", "T1/b", "T1/c"]):
        raise_alarm(manager, float(time), key=key)
    manager.shelve(2, operator=OPERATOR, time=5.0, until=50.0)
    manager.shelve(1, operator=OPERATOR, time=6.0, until=40.0)
    manager.shelve(3, operator=OPERATOR, time=6.0, until=60.0)
    manager.clear("T1/b", time=10.0, reason="agrees again")
    assert manager.tick(39.9) == []
    assert [alarm.state for alarm in manager.alarms()] == [SHELVED] * 3
    expired = manager.tick(55.0)
    assert [(t.alarm_id, t.to_state, t.time, t.operator) for t in expired] == [
        (1, UNACKNOWLEDGED, 55.0, None), (2, NORMAL, 55.0, None)]
    assert expired[0].reason == "shelf expired at 40 s"
    assert manager.tick(55.0) == []
    assert [t.alarm_id for t in manager.tick(60.0)] == [3]
    assert all(alarm.shelved_until is None for alarm in manager.alarms())


def test_ids_follow_first_activation_and_a_key_keeps_its_id() -> None:
    manager = AlarmManager()
    for time, key in enumerate(["T2/comms", "T1/ia_r/sensor-fault", "T1/n_r/range"]):
        (transition,) = raise_alarm(manager, float(time), key=key)
        assert transition.alarm_id == time + 1
    manager.acknowledge(1, operator=OPERATOR, time=5.0)
    manager.clear("T2/comms", time=6.0, reason="data again")
    (again,) = raise_alarm(manager, 7.0, key="T2/comms")
    assert again.alarm_id == 1
    assert [(alarm.id, alarm.key) for alarm in manager.alarms()] == [
        (1, "T2/comms"), (2, "T1/ia_r/sensor-fault"), (3, "T1/n_r/range")]
    by_key = manager.by_key("T1/n_r/range")
    assert by_key is not None and by_key.id == 3 and manager.get(3) == by_key


def test_standing_lists_only_the_alarms_that_need_the_operator() -> None:
    manager = AlarmManager()
    for time, key in enumerate("abcdefg"):
        raise_alarm(manager, float(time), key=key)
    manager.acknowledge(2, operator=OPERATOR, time=10.0)
    manager.clear("c", time=10.0, reason="gone")
    manager.acknowledge(4, operator=OPERATOR, time=10.0)
    manager.clear("d", time=11.0, reason="gone")
    manager.shelve(5, operator=OPERATOR, time=10.0, until=20.0)
    manager.suppress("f", time=10.0, reason="stopped")
    manager.remove_from_service(7, operator=OPERATOR, time=10.0)
    assert [(alarm.key, alarm.state) for alarm in manager.standing()] == [
        ("a", UNACKNOWLEDGED), ("b", ACKNOWLEDGED), ("c", RETURNED)]


def test_restore_resumes_exactly_where_the_snapshot_was_taken() -> None:
    manager = AlarmManager()
    for time, key in enumerate(["T1/a", "T1/b", "T2/comms"]):
        raise_alarm(manager, float(time), key=key)
    manager.acknowledge(1, operator=OPERATOR, time=4.0)
    manager.shelve(2, operator=OPERATOR, time=4.0, until=30.0)
    manager.clear("T2/comms", time=5.0, reason="data again")
    snapshot = json.loads(json.dumps(manager.get_state()))
    restored = AlarmManager.from_state(snapshot)
    assert restored.alarms() == manager.alarms()
    assert restored.get_state() == manager.get_state()
    (new,) = raise_alarm(restored, 6.0, key="T3/comms")
    assert new.alarm_id == 4
    assert [t.to_state for t in restored.tick(30.0)] == [UNACKNOWLEDGED]
    assert restored.acknowledge(3, operator=OPERATOR, time=31.0)[0].to_state is NORMAL


def test_restore_refuses_a_damaged_snapshot() -> None:
    manager = reach(ACKNOWLEDGED, True)
    good = manager.get_state()
    alarm = good["alarms"][0]
    damaged = [
        ({**good, "version": 2}, "version 2; expected 1"),
        ({**good, "alarms": [alarm, {**alarm, "key": "T1/other"}]}, "holds alarm 1"),
        ({**good, "next_id": 1}, "next_id 1 is not above every alarm id"),
        ({**good, "alarms": [{**alarm, "state": "alarming"}]}, "state 'alarming' is not one of"),
        ({**good, "alarms": [{k: v for k, v in alarm.items() if k != "key"}]}, "lacks .* key"),
    ]
    for snapshot, problem in damaged:
        with pytest.raises(AlarmError, match=problem):
            AlarmManager.from_state(snapshot)


def test_records_convert_to_json_ready_dictionaries_and_back() -> None:
    manager = reach(SHELVED, True)
    alarm = manager.get(1)
    record = alarm.to_dict()
    assert json.loads(json.dumps(record)) == record
    assert (record["state"], record["priority"], record["shelved_until"]) == (
        "shelved", "high", SHELF_END)
    assert type(record["state"]) is str
    assert Alarm.from_dict(record) == alarm
    (transition,) = manager.unshelve(1, operator=OPERATOR, time=9.0)
    assert transition.to_dict() == {
        "alarm_id": 1, "key": KEY, "time": 9.0, "from_state": "shelved",
        "to_state": "active-unacknowledged", "reason": "unshelved", "operator": OPERATOR,
        "wall_time": None}
    assert AlarmTransition.from_dict(transition.to_dict()) == transition


def test_enum_values_are_the_published_names() -> None:
    assert [state.value for state in AlarmState] == [
        "normal", "active-unacknowledged", "active-acknowledged", "returned-unacknowledged",
        "shelved", "suppressed", "out-of-service"]
    assert [priority.value for priority in Priority] == ["high", "medium", "low", "diagnostic"]


def test_a_one_shot_shelf_lasts_until_the_condition_clears() -> None:
    manager = AlarmManager()
    raise_alarm(manager, 0.0)
    raise_alarm(manager, 1.0, key="T1/b")
    manager.acknowledge(2, operator=OPERATOR, time=2.0)
    for alarm_id in (1, 2):
        (shelved,) = manager.shelve_until_clear(alarm_id, operator=OPERATOR, time=3.0)
        assert (shelved.to_state, shelved.operator, shelved.reason) == (
            SHELVED, OPERATOR, "shelved until it clears")
    limit = 3.0 + LONGEST_SHELF  # at the latest, as every shelf
    assert all((a.shelved_until, a.shelved_until_clear) == (limit, True) for a in manager.alarms())
    assert raise_alarm(manager, 4.0) == [] and manager.tick(limit - 1.0) == []
    assert manager.standing() == []
    (ended,) = manager.clear(KEY, time=5.0, reason="agrees again")
    assert (ended.from_state, ended.to_state, ended.operator) == (SHELVED, NORMAL, None)
    assert ended.reason == "one-shot shelf ended, the condition cleared: agrees again"
    alarm = manager.get(1)
    assert (alarm.state, alarm.active, alarm.shelved_until_clear) == (NORMAL, False, False)
    (again,) = raise_alarm(manager, 6.0)  # the next occurrence is annunciated
    assert again.to_state is UNACKNOWLEDGED
    assert [t.to_state for t in manager.clear("T1/b", time=7.0, reason="gone")] == [NORMAL]


def test_a_one_shot_shelf_whose_condition_stays_ends_at_the_longest_shelf() -> None:
    manager = reach(UNACKNOWLEDGED, True)
    manager.shelve_until_clear(1, operator=OPERATOR, time=4.0)
    assert manager.tick(4.0 + LONGEST_SHELF - 1.0) == []
    (back,) = manager.tick(4.0 + LONGEST_SHELF)
    assert (back.from_state, back.to_state) == (SHELVED, UNACKNOWLEDGED)
    assert manager.get(1).shelved_until_clear is False


def test_a_one_shot_shelf_ends_early_by_unshelve_suppression_or_service() -> None:
    manager = reach(UNACKNOWLEDGED, True)
    manager.shelve_until_clear(1, operator=OPERATOR, time=4.0)
    assert manager.unshelve(1, operator=OPERATOR, time=5.0)[0].to_state is UNACKNOWLEDGED
    assert manager.get(1).shelved_until_clear is False
    manager.shelve_until_clear(1, operator=OPERATOR, time=6.0)
    manager.suppress(KEY, time=7.0, reason="thruster stopped")
    assert manager.clear(KEY, time=8.0, reason="gone") == []
    assert (manager.get(1).state, manager.get(1).shelved_until_clear) == (SUPPRESSED, False)
    assert manager.unsuppress(KEY, time=9.0, reason="running")[0].to_state is NORMAL


@pytest.mark.parametrize(("start", "active", "problem"), [
    (NORMAL, False, "its condition is gone, so a shelf until it clears would end at once"),
    (RETURNED, False, "its condition is gone"),
    (SHELVED, True, "is already shelved until 100 s"),
    (OUT_OF_SERVICE, True, "is out of service; return it to service first"),
])
def test_a_one_shot_shelf_is_refused_where_it_cannot_hold(
    start: AlarmState, active: bool, problem: str
) -> None:
    manager = reach(start, active)
    before = manager.get_state()
    with pytest.raises(AlarmError, match=f"^alarm 1 \\({KEY}\\)(:)? {problem}"):
        manager.shelve_until_clear(1, operator=OPERATOR, time=10.0)
    assert manager.get_state() == before
    if start is SHELVED:
        manager.unshelve(1, operator=OPERATOR, time=10.0)
        manager.shelve_until_clear(1, operator=OPERATOR, time=11.0)
        with pytest.raises(AlarmError, match="is already shelved until it clears"):
            manager.shelve(1, operator=OPERATOR, time=12.0, until=50.0)


def test_a_one_shot_shelf_survives_a_restart_and_an_older_snapshot_still_loads() -> None:
    manager = reach(ACKNOWLEDGED, True)
    manager.shelve_until_clear(1, operator=OPERATOR, time=4.0)
    snapshot = json.loads(json.dumps(manager.get_state()))
    assert snapshot["alarms"][0]["shelved_until_clear"] is True
    restored = AlarmManager.from_state(snapshot)
    assert restored.get_state() == manager.get_state()
    assert restored.clear(KEY, time=5.0, reason="gone")[0].to_state is NORMAL
    older = reach(SHELVED, True).get_state()  # as written before one-shot shelves existed
    for record in older["alarms"]:
        del record["shelved_until_clear"]
    alarm = AlarmManager.from_state(older).get(1)
    assert (alarm.state, alarm.shelved_until, alarm.shelved_until_clear) == (
        SHELVED, SHELF_END, False)
