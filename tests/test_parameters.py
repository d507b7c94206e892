"""Every constructor checks its parameters and names the bad one (ParameterError)."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from dpfdi.detect import DetectionSettings
from dpfdi.detect.cusum import MeanCusum
from dpfdi.detect.freeze import FreezeTest
from dpfdi.detect.glr import DriftGlr
from dpfdi.detect.range import RangeCheck
from dpfdi.detect.variance import VarianceCusum
from dpfdi.diagnosis import Diagnosis
from dpfdi.errors import DpfdiError, ParameterError
from dpfdi.filters import GaussianSmoother
from dpfdi.rules.decision import Decision
from dpfdi.rules.fault_identification import FaultEstimate
from dpfdi.sensors import Bias, Drift, Gain, Instrument, Precision, Stuck
from dpfdi.supervisor.events import Event
from dpfdi.supervisor.monitor import Evidence
from dpfdi.supervisor.scheduler import SupervisorOptions

BAD: list[tuple[Callable[[], object], str]] = [
    (lambda: VarianceCusum(-3), "VarianceCusum: threshold -3: expected a positive number"),
    (lambda: VarianceCusum(5.0, ratio=0.5), "VarianceCusum: ratio 0.5"),
    (lambda: DriftGlr(5, window=0), "DriftGlr: window 0: expected a whole number of at least"),
    (lambda: DriftGlr(math.nan), "DriftGlr: threshold nan"),
    (lambda: MeanCusum(0.5), "MeanCusum: component_run_length 0.5"),
    (lambda: MeanCusum(1e4, shifts=()), "MeanCusum: shifts ()"),
    (lambda: MeanCusum(1e4, shifts=(1.0, -2.0)), "MeanCusum: shift -2.0"),
    (lambda: FreezeTest(1), "FreezeTest: repeats 1"),
    (lambda: FreezeTest(5, resolution=-1.0), "FreezeTest: resolution -1.0"),
    (lambda: RangeCheck(3.0, 1.0), "RangeCheck: low 3.0, high 1.0: expected low < high"),
    (lambda: GaussianSmoother(sample_rate=0), "GaussianSmoother: sample_rate 0"),
    (lambda: GaussianSmoother(width=-0.3), "GaussianSmoother: width -0.3"),
    (lambda: DetectionSettings(false_alarm_interval=0.0), "false_alarm_interval 0.0"),
    (lambda: DetectionSettings(run_length=1.0), "DetectionSettings: run_length 1.0"),
    (lambda: DetectionSettings(horizon=-1.0), "DetectionSettings: horizon -1.0"),
    (lambda: SupervisorOptions(confirmation_time=-1.0), "confirmation_time -1.0"),
    (lambda: SupervisorOptions(communication_timeout=0.0), "communication_timeout 0.0"),
    (lambda: Instrument("ia", "current", "A", noise=-1.0), "Instrument: noise -1.0"),
    (lambda: Bias("ia", start=-1.0, size=1.0), "Bias: start -1.0"),
    (lambda: Bias("ia", start=5.0, end=2.0, size=1.0), "Bias: end 2.0: expected a number above 5"),
    (lambda: Drift("ia", start=0.0, rate=math.inf), "Drift: rate inf"),
    (lambda: Precision("ia", start=0.0, sigma=-2.0), "Precision: sigma -2.0"),
    (lambda: Gain("ia", start=0.0, factor=math.nan), "Gain: factor nan"),
    (lambda: Stuck("ia", start=0.0, value=math.inf), "Stuck: value inf"),
    (lambda: Diagnosis("broken", (), []), "Diagnosis.status: 'broken' is not one of"),
    (lambda: Decision("maybe"), "Decision.status: 'maybe'"),
    (lambda: Event(0.0, "gossip", "T1", ""), "Event.kind: 'gossip'"),
    (lambda: Evidence("hunch", "n", 0.0, "mean", 0.0), "Evidence.kind: 'hunch'"),
    (lambda: FaultEstimate("wobble", 0.0), "FaultEstimate.kind: 'wobble'"),
]


@pytest.mark.parametrize(("build", "message"), BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_a_bad_parameter_is_refused_at_construction_naming_it(
    build: Callable[[], object], message: str
) -> None:
    with pytest.raises(ParameterError) as caught:
        build()
    assert message in str(caught.value)
    assert isinstance(caught.value, DpfdiError) and isinstance(caught.value, ValueError)


def test_the_limits_themselves_are_accepted() -> None:
    assert DriftGlr(math.inf).threshold == math.inf  # a test that never alarms
    assert FreezeTest(2, resolution=0.0).repeats == 2
    assert RangeCheck().low == -math.inf
    assert GaussianSmoother(sample_rate=1).sample_rate == 1.0
    assert SupervisorOptions(confirmation_time=0.0).confirmation_time == 0.0
