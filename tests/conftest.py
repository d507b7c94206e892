"""Shared fixtures: one identified model and one supervision run per test session.

``make quick`` runs the tests not marked ``slow``: unit tests, one case per fault type
of every test parametrized by ``kind``, and the command-line errors through typer's
``CliRunner``. Marked ``slow`` here: the other fault cases, and the tests of
:data:`SLOW` — whole files that start real processes, servers or a browser, and the
long acceptance runs. ``make test`` runs everything.
"""

from __future__ import annotations

from collections.abc import Sequence

import pytest

from dpfdi.configuration import THRUSTER
from dpfdi.identify import IdentifiedModel, identify
from dpfdi.plant import PlantRun, StepTest, simulate
from dpfdi.scenario import SUPERVISION_PROFILE
from dpfdi.sensors import measure


@pytest.fixture(scope="session")
def step_run() -> PlantRun:
    return simulate(StepTest(), 600.0)


@pytest.fixture(scope="session")
def model(step_run: PlantRun) -> IdentifiedModel:
    return identify(measure(step_run, seed=1), THRUSTER)


@pytest.fixture(scope="session")
def supervision_run() -> PlantRun:
    return simulate(SUPERVISION_PROFILE, 300.0)


#: Tests ``make quick`` leaves to ``make test``: a file, or a file and a test function.
SLOW = (
    "test_run.py",  # dpfdi run as real processes, kill -9 and resume
    "test_cli.py",  # every command as a real process
    "test_hmi.py",  # a browser against a live supervisor
    "test_opcua_live.py",  # an OPC UA server and client
    "test_station_keeping.py::test_a_fault_free_hour_in_moderate_weather_raises_no_alarm",
    "test_station_keeping.py::test_propeller_fouling_is_a_process_parameter_change_not_a_sensor_fault",
    "test_station_keeping.py::test_a_sudden_change_of_the_load_is_a_model_mismatch_not_a_sensor_fault",
    "test_station_keeping.py::test_faults_on_two_thrusters_are_each_named_with_their_thruster",
    "test_fleet.py::test_the_fleet_resumes_from_its_checkpoint",
)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "slow: left out of `make quick` (real processes, long runs, repeated cases)"
    )


def pytest_collection_modifyitems(config: pytest.Config, items: Sequence[pytest.Item]) -> None:
    """Mark :data:`SLOW`, and every fault case after the first of its type."""
    first_of_type: set[tuple[str, object]] = set()
    for item in items:
        name = getattr(item, "originalname", item.name)
        where = (item.path.name, f"{item.path.name}::{name}")
        callspec = getattr(item, "callspec", None)
        repeated = False
        if callspec is not None and "kind" in callspec.params:
            key = (where[1], callspec.params["kind"])
            repeated = key in first_of_type
            first_of_type.add(key)
        if repeated or any(entry in SLOW for entry in where):
            item.add_marker(pytest.mark.slow)
