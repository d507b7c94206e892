"""Shared fixtures: one identified model and one supervision run per test session.

``make quick`` runs the tests not marked ``slow``: unit tests, one case per fault type
of every test parametrized by ``kind``, and the command-line errors through typer's
``CliRunner``. Marked ``slow`` here: the other fault cases, and the tests of
:data:`SLOW` — whole files that start real processes, servers or a browser, and the
long acceptance runs. ``make test`` runs everything.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.identify import IdentifiedModel, identify
from dpfdi.plant import Response, StepTest, simulate
from dpfdi.scenario import SUPERVISION_PROFILE
from dpfdi.sensors import measure


@pytest.fixture(scope="session")
def step_run() -> Response:
    return simulate(StepTest(), 600.0)


@pytest.fixture(scope="session")
def model(step_run: Response) -> IdentifiedModel:
    return identify(measure(step_run, seed=1), THRUSTER)


@pytest.fixture
def alarm_store(tmp_path: Path) -> Path:
    """A store whose alarm 1 (T2.n) stands unacknowledged and alarm 2 (T1.ia) is normal."""
    from dpfdi.store import Store
    from dpfdi.supervisor import AlarmManager, Priority

    alarms = AlarmManager()
    alarms.activate("T2/n/sensor-fault", time=812.3, source="T2", sensor="n",
                    kind="sensor-fault", priority=Priority.HIGH, message="n: bias 0.049")
    alarms.activate("T1/ia/range", time=813.0, source="T1", sensor="ia", kind="range",
                    priority=Priority.LOW, message="ia out of range")
    alarms.acknowledge(2, operator="dpo", time=814.0)
    alarms.clear("T1/ia/range", time=815.0, reason="back in range")
    path = tmp_path / "vessel.db"
    with Store(path) as store:
        for alarm in alarms.alarms():
            store.save_alarm(alarm)
    return path


@pytest.fixture(scope="session")
def supervision_run() -> Response:
    return simulate(SUPERVISION_PROFILE, 300.0)


#: Tests ``make quick`` leaves to ``make test``: a whole file, or a file's test function.
SLOW = (
    "test_run.py",  # dpfdi run as real processes, kill -9 and resume
    "test_cli.py",  # every command as a real process
    "test_readme.py",  # the README's console examples, in order, as real processes
    "test_hmi.py",  # a browser against a live supervisor
    "test_opcua_live.py",  # an OPC UA server and client
    "test_station_keeping.py",  # hours of the vessel in station keeping
    "test_fleet.py::test_the_fleet_resumes_from_its_checkpoint",
    "test_robustness.py::test_the_stream_gives_the_batch_verdict_at_sea",
    "test_robustness.py::test_diagnose_from_the_command_line_at_sea",
    "test_pump_cli.py::test_run_isolates_the_t1_bias_and_raises_its_alarm",
)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "slow: left out of `make quick` (real processes, long runs, repeated cases)"
    )


def pytest_collection_modifyitems(config: pytest.Config, items: Sequence[pytest.Item]) -> None:
    """Mark :data:`SLOW` slow; of a test parametrized by fault ``kind``, the first case of
    each kind stays quick (in a slow file too) and the others are slow."""
    first_of_type: set[tuple[str, object]] = set()
    for item in items:
        name = getattr(item, "originalname", item.name)
        where = (item.path.name, f"{item.path.name}::{name}")
        callspec = getattr(item, "callspec", None)
        if callspec is not None and "kind" in callspec.params:
            key = (where[1], callspec.params["kind"])
            slow = key in first_of_type
            first_of_type.add(key)
        else:
            slow = any(entry in SLOW for entry in where)
        if slow:
            item.add_marker(pytest.mark.slow)
