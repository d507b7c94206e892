"""Shared fixtures: one identified model and one supervision run per test session."""

from __future__ import annotations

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
