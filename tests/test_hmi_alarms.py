"""The operator station's alarm pages and actions in process (FastAPI's test client, no socket).

Sessions are opened directly on the station, as a login would open them; the browser's
side of the same pages is tests/test_hmi.py's.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

from dpfdi.application.commands import LONGEST_SHELF, record_action, record_comment
from dpfdi.configuration import default_config
from dpfdi.hmi.context import Station
from dpfdi.hmi.main import create_app
from dpfdi.hmi.security import SESSION_COOKIE
from dpfdi.hmi.users import Role, User, Users

with warnings.catch_warnings():  # Starlette's own deprecation of its client over httpx
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient


@pytest.fixture
def station(alarm_store: Path) -> Station:
    """A station on a store whose alarm 1 (T2.n) stands and alarm 2 (T1.ia) is normal."""
    db = alarm_store
    users = {name: User(name, role, "not used: sessions are opened directly")
             for name, role in (("chief", Role.ENGINEER), ("jsmith", Role.OPERATOR))}
    return Station(db=db, config=default_config(), config_text="", users=Users(users))


def logged_in(station: Station, name: str) -> tuple[TestClient, str]:
    """A client with a session of user ``name``, and the session's CSRF token."""
    session = station.sessions.open(station.users._users[name])
    client = TestClient(create_app(station), base_url="http://127.0.0.1")
    client.cookies.set(SESSION_COOKIE, session.token)
    return client, session.csrf


def record(station: Station) -> tuple[object, ...]:
    with station.store() as store:
        return (store.alarms(), store.transitions(), store.events(), store.comments(),
                store.load_state("commands"))


def table(page: str, table_id: str) -> list[list[str]]:
    """The cells of each body row of the table ``table_id``, their markup removed."""
    body = page.split(f'id="{table_id}"', 1)[1].split("<tbody>", 1)[1].split("</tbody>", 1)[0]
    return [[re.sub(r"<[^>]+>", "", cell).strip() for cell in re.findall(r"<td[^>]*>(.*?)</td>",
                                                                         row, re.S)]
            for row in re.findall(r"<tr[^>]*>(.*?)</tr>", body, re.S)]


def test_an_engineer_shelves_an_alarm_until_its_condition_clears(station: Station) -> None:
    client, csrf = logged_in(station, "chief")
    form = client.get("/alarms").text
    assert 'id="shelve-until-clear"' in form and f'max="{LONGEST_SHELF:.0f}"' in form
    answer = client.post("/alarms/actions", follow_redirects=False, data={
        "csrf_token": csrf, "action": "shelve-until-clear", "alarm_id": "1",
        "comment": "pick-up being replaced", "duration": "600"})
    assert answer.status_code == 303
    with station.store() as store:
        alarm = store.alarm(1)
        (queued,) = store.load_state("commands")
    assert alarm is not None and alarm.state.value == "shelved"
    assert alarm.shelved_until is not None and alarm.shelved_until_clear  # ends at 12 h at most
    assert (queued["action"], queued["duration"], queued["operator"]) == (
        "shelve-until-clear", None, "chief")
    (hidden,) = table(client.get("/alarms").text, "hidden-alarms")
    assert hidden[1] == "1" and hidden[3] == "shelved" and hidden[-1] == "until it clears"
    assert "the condition clears (one-shot)" in client.get("/alarms/1").text


def test_a_one_shot_shelf_refused_writes_nothing(station: Station) -> None:
    client, csrf = logged_in(station, "chief")
    before = record(station)
    headers = {"X-CSRF-Token": csrf}
    cases = [
        ("/api/alarms/1/shelve-until-clear", {}, 400, "shelving needs a reason"),
        ("/api/alarms/2/shelve-until-clear", {"comment": "nuisance"}, 409,
         "its condition is gone"),
        ("/api/alarms/1/shelve", {"comment": "nuisance", "duration": LONGEST_SHELF + 1}, 400,
         f"at most {LONGEST_SHELF:g} s"),
    ]
    for path, body, status, problem in cases:
        answer = client.post(path, json=body, headers=headers)
        assert answer.status_code == status and problem in answer.json()["detail"]
    operator, token = logged_in(station, "jsmith")
    refused = operator.post("/api/alarms/1/shelve-until-clear", json={"comment": "nuisance"},
                            headers={"X-CSRF-Token": token})
    assert refused.status_code == 403 and "only an engineer" in refused.json()["detail"]
    assert record(station) == before
    longest = client.post("/api/alarms/1/shelve", headers=headers,
                          json={"comment": "nuisance", "duration": LONGEST_SHELF})
    assert longest.status_code == 200
    assert longest.json()["alarm"]["shelved_until"] == 815.0 + LONGEST_SHELF


def test_the_alarm_page_shows_its_comments_with_who_when_and_the_action(
    station: Station,
) -> None:
    with station.store() as store:
        record_comment(store, 1, "dpo", "pick-up loose")
        record_action(store, "acknowledge", [1], "chief", comment="pick-up replaced")
        record_comment(store, 2, "dpo", "on the other alarm")
        wall_times = [c.wall_time for c in store.comments(1)]
    client, _ = logged_in(station, "jsmith")
    page = client.get("/alarms/1").text
    assert "Comments (2)" in page
    assert table(page, "alarm-comments") == [
        ["815.0", wall_times[0], "dpo", "comment", "pick-up loose"],
        ["815.0", wall_times[1], "chief", "acknowledge", "pick-up replaced"],
    ]
    with station.store() as store:
        record_comment(store, 1, "dpo", "<b>not markup</b>")
    escaped = client.get("/alarms/1").text
    assert "&lt;b&gt;not markup&lt;/b&gt;" in escaped and "<b>not markup</b>" not in escaped
    (other,) = table(client.get("/alarms/2").text, "alarm-comments")
    assert [other[2], other[4]] == ["dpo", "on the other alarm"]
