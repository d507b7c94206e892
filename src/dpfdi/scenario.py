"""The paper's scenario end to end: step test, identification, supervision with a fault."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd

from dpfdi.configuration import THRUSTER
from dpfdi.diagnosis import Diagnosis, diagnose
from dpfdi.identify.fit import identify
from dpfdi.identify.model import IdentifiedModel
from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.profiles import StepTest
from dpfdi.plant.simulate import simulate
from dpfdi.sensors.faults import Bias, Fault
from dpfdi.sensors.instruments import measure

__all__ = ["PAPER_FAULT", "SUPERVISION_PROFILE", "Scenario", "run_scenario"]

#: The paper's fault: a shift of the redundant armature-current sensor (5 % of rated current).
PAPER_FAULT = Bias("ia_r", start=120.0, size=200.0)

#: Set-point sequence during supervision (fractions of rated torque, 25 s each).
SUPERVISION_PROFILE = StepTest(levels=(0.3, 0.7, 0.5, 0.9, 0.2, -0.4, 0.6), dwell=25.0)


@dataclass(frozen=True)
class Scenario:
    """Everything the scenario produced."""

    identification_data: pd.DataFrame
    model: IdentifiedModel
    supervision_data: pd.DataFrame
    faults: tuple[Fault, ...]
    diagnosis: Diagnosis


def run_scenario(
    faults: Sequence[Fault] = (PAPER_FAULT,),
    *,
    seed: int = 0,
    step_test_duration: float = 600.0,
    supervision_duration: float = 300.0,
    parameters: ThrusterParameters | None = None,
) -> Scenario:
    """Simulate a step test, identify the model, supervise a run with ``faults``.

    >>> result = run_scenario(supervision_duration=200.0)
    >>> result.diagnosis.faulty_group, result.diagnosis.faulty_device
    ("MVa'", 'ia_r')
    """
    parameters = parameters or ThrusterParameters()
    step_run = simulate(StepTest(), step_test_duration, parameters)
    identification_data = measure(step_run, seed=seed)
    model = identify(identification_data, THRUSTER, source="step test")
    supervision_run = simulate(SUPERVISION_PROFILE, supervision_duration, parameters)
    supervision_data = measure(supervision_run, faults, seed=seed + 1)
    verdict = diagnose(supervision_data, model, THRUSTER)
    return Scenario(identification_data, model, supervision_data, tuple(faults), verdict)
