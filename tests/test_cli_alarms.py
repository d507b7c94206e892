"""The alarm list's commands through the command line: comments, shelves and their record."""

from __future__ import annotations

import json
import time
import types
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dpfdi.cli import app
from dpfdi.store import Store
from dpfdi.supervisor import AlarmManager
from dpfdi.supervisor.alarms import LONGEST_SHELF

runner = CliRunner()


@pytest.fixture
def db(alarm_store: Path) -> Path:
    """A store whose alarm 1 (T2.n) stands unacknowledged and alarm 2 (T1.ia) is normal."""
    return alarm_store


def invoke(*args: str | Path) -> tuple[int, str]:
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output


def listed(db: Path) -> dict[int, dict[str, object]]:
    code, output = invoke("alarms", "--db", db, "--all", "--json")
    assert code == 0, output
    return {record["id"]: record for record in map(json.loads, output.splitlines())}


def test_comments_and_an_acknowledgment_note_are_shown_with_their_alarm(db: Path) -> None:
    code, output = invoke("comment", "1", "--text", "pick-up loose", "--operator", "dpo",
                          "--db", db)
    assert code == 0 and "alarm 1: comment by dpo at" in output
    assert invoke("ack", "1", "--operator", "chief", "--comment", "pick-up replaced",
                  "--db", db)[0] == 0
    comments = listed(db)[1]["comments"]
    assert [(c["operator"], c["text"], c["action"]) for c in comments] == [  # type: ignore[union-attr]
        ("dpo", "pick-up loose", "comment"), ("chief", "pick-up replaced", "acknowledge")]
    assert listed(db)[2]["comments"] == []
    code, table = invoke("alarms", "--db", db)
    assert code == 0
    lines = table.splitlines()
    message = next(k for k, line in enumerate(lines) if "n: bias 0.049" in line)
    assert "dpo: pick-up loose" in lines[message + 1]
    assert "chief: pick-up replaced" in lines[message + 2]
    wide = invoke("alarms", "--db", db, "--wide")[1]
    assert "dpo: pick-up loose" in wide and "Z dpo: pick-up loose" in wide
    with Store(db) as store:
        journal = [e.message for e in store.events(kind="alarm")]
    assert journal == ["dpo commented alarm 1: pick-up loose", "chief acknowledged alarm 1"]


def test_a_bad_comment_is_one_line_and_exit_2(db: Path) -> None:
    for args, problem in ((["7", "--text", "x"], "no alarm 7 (alarms: 1, 2)"),
                          (["1", "--text", "  "], "the comment is empty")):
        code, output = invoke("comment", *args, "--operator", "dpo", "--db", db)
        assert code == 2 and problem in output and "Traceback" not in output
        assert len(output.strip().splitlines()) == 1
    with Store(db) as store:
        assert store.comments() == []


def test_shelve_hides_the_alarm_in_the_record_and_unshelve_brings_it_back(db: Path) -> None:
    code, output = invoke("shelve", "1", "--minutes", "30", "--operator", "chief",
                          "--comment", "pick-up being replaced", "--db", db)
    assert code == 0 and "until t = 2615.0 s" in output
    shelved = listed(db)[1]
    # the store's clock is its last change, at 815 s
    assert (shelved["state"], shelved["shelved_until"]) == ("shelved", 815.0 + 1800.0)
    assert [a for a in listed(db).values() if a["state"] == "shelved"] == [shelved]
    assert "shelved" not in invoke("alarms", "--db", db)[1]  # not standing: not listed
    assert "shelved until t = 2615.0 s" in invoke("alarms", "--db", db, "--all")[1]
    with Store(db) as store:
        queued = store.load_state("commands")
        shelf = store.transitions(1)[-1]
        (note,) = store.comments(1)
    assert [(c["action"], c["duration"]) for c in queued] == [("shelve", 1800.0)]
    assert (shelf.to_state.value, shelf.operator) == ("shelved", "chief")
    assert shelf.reason == "shelved until 2615 s: pick-up being replaced"
    assert (note.action, note.text) == ("shelve", "pick-up being replaced")
    code, output = invoke("unshelve", "1", "--operator", "chief", "--db", db)
    assert code == 0 and "active-unacknowledged" in output
    assert listed(db)[1]["state"] == "active-unacknowledged"


def test_a_shelf_refused_is_one_line_exit_2_and_nothing_written(db: Path) -> None:
    cases = ((["1", "--minutes", "0"], "--minutes 0: expected more than 0 and at most 720"),
             (["1", "--minutes", "721"], "at most 720"),
             (["9", "--minutes", "5"], "no alarm 9"))
    for args, problem in cases:
        code, output = invoke("shelve", *args, "--operator", "chief", "--db", db)
        assert code == 2 and problem in output and "Traceback" not in output
    code, output = invoke("unshelve", "1", "--operator", "chief", "--db", db)
    assert code == 2 and "is not shelved" in output
    with Store(db) as store:
        assert store.load_state("commands") is None and store.alarm(1).state.value == (  # type: ignore[union-attr]
            "active-unacknowledged")


def test_a_shelf_made_with_no_supervisor_running_ends_by_the_wall_clock(db: Path) -> None:
    assert invoke("shelve", "1", "--minutes", "1", "--operator", "chief", "--db", db)[0] == 0
    with Store(db) as store:
        idle = store.load_state("idle-shelves")
        store.save_state("idle-shelves", {"1": idle["1"] - 61.0})  # a minute and more ago
    assert listed(db)[1]["state"] == "active-unacknowledged"
    with Store(db) as store:
        assert store.transitions(1)[-1].reason == "shelf expired at 875 s"


def test_shelve_until_clear_holds_until_the_supervisor_sees_the_condition_clear(db: Path) -> None:
    from dpfdi.application.commands import apply_command, snapshot, store_time

    with Store(db) as store:
        running = AlarmManager.from_state(snapshot(store))  # the supervisor's own list
        store_now = store_time(store)
    before = time.time()
    code, output = invoke("shelve", "1", "--until-clear", "--operator", "chief",
                          "--comment", "pick-up being replaced", "--db", db)
    assert code == 0 and "shelved by chief until its condition clears" in output
    shelved = listed(db)[1]
    assert (shelved["state"], shelved["shelved_until_clear"]) == ("shelved", True)
    end = store_now + LONGEST_SHELF
    latest = f"shelved until its condition clears, at the latest t = {end:.1f} s"
    assert latest in invoke("alarms", "--db", db, "--all")[1]
    assert shelved["shelved_until"] == pytest.approx(store_now + LONGEST_SHELF)  # at the latest
    with Store(db) as store:
        (queued,) = store.load_state("commands")
        # No supervisor runs: the wall clock ends it at the longest shelf if nothing clears it.
        (idle,) = store.load_state("idle-shelves").values()
        assert before + LONGEST_SHELF <= idle <= time.time() + LONGEST_SHELF
        assert store.transitions(1)[-1].reason == (
            "shelved until it clears: pick-up being replaced")
        assert [e.message for e in store.events(kind="alarm")] == [
            "chief shelved alarm 1 until it clears"]
    assert (queued["action"], queued["duration"]) == ("shelve-until-clear", None)
    apply_command(types.SimpleNamespace(alarms=running), queued, 900.0)
    assert running.get(1).shelved_until_clear and running.tick(900.0 + LONGEST_SHELF - 1) == []
    (ended,) = running.clear("T2/n/sensor-fault", time=950.0, reason="agrees again")
    assert (ended.to_state.value, running.get(1).shelved_until_clear) == ("normal", False)


@pytest.mark.parametrize(("args", "problem"), [
    (["--minutes", "5", "--until-clear"], "give either --minutes N or --until-clear, not both"),
    ([], "give either --minutes N or --until-clear"),
])
def test_shelve_takes_exactly_one_of_minutes_and_until_clear(
    db: Path, args: list[str], problem: str
) -> None:
    code, output = invoke("shelve", "1", *args, "--operator", "chief", "--db", db)
    assert code == 2 and problem in output and "Traceback" not in output
    assert len(output.strip().splitlines()) == 1
    code, output = invoke("shelve", "2", "--until-clear", "--operator", "chief", "--db", db)
    assert code == 2 and "its condition is gone" in output
    with Store(db) as store:
        assert store.load_state("commands") is None
        assert [a.state.value for a in store.alarms()] == ["active-unacknowledged", "normal"]
