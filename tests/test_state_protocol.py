"""Every sequential test resumes from its saved state exactly: get_state → JSON → set_state.

One generic contract for every detector, as river's ``test_estimators.py`` runs every
estimator through the same checks: a test rebuilt with the same parameters and given
the saved state gives, on the samples that follow, the same statistic bit for bit as
the test that never stopped.
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np
import pytest

from dpfdi.detect.base import SequentialTest
from dpfdi.detect.cusum import MeanCusum
from dpfdi.detect.freeze import FreezeTest
from dpfdi.detect.glr import DriftGlr
from dpfdi.detect.range import RangeCheck
from dpfdi.detect.variance import VarianceCusum

TESTS: dict[str, Callable[[], SequentialTest]] = {
    "mean": lambda: MeanCusum(1e4),
    "variance": lambda: VarianceCusum(12.0),
    "drift": lambda: DriftGlr(15.0, window=60),
    "freeze": lambda: FreezeTest(4, resolution=0.5),
    "range": lambda: RangeCheck(-2.5, 2.5),
}


@pytest.mark.parametrize("name", TESTS)
def test_a_test_resumed_from_its_json_state_continues_bit_for_bit(name: str) -> None:
    rng = np.random.default_rng(7)
    # Noise, then a shift with coarse steps: every test's memory is busy at the cut.
    samples = np.concatenate([rng.standard_normal(300),
                              np.round(0.8 + rng.standard_normal(300), 0)])
    samples[398:402] = 1.0  # the freeze test counts repeats across the cut
    running = TESTS[name]()
    before = running.run(samples[:400])
    resumed = TESTS[name]()
    resumed.set_state(json.loads(json.dumps(running.get_state())))
    assert resumed.statistic == running.statistic == before[-1]
    after = running.run(samples[400:])
    assert np.array_equal(resumed.run(samples[400:]), after)
    if name != "range":  # the others remember the samples before the cut
        assert not np.array_equal(TESTS[name]().run(samples[400:]), after)


def product_classes() -> list[type]:
    """Every class defined in a module of the product."""
    import importlib
    import inspect
    import pkgutil

    import dpfdi

    found = []
    for info in pkgutil.walk_packages(dpfdi.__path__, "dpfdi."):
        if info.name.endswith("__main__"):  # runs the command line
            continue
        module = importlib.import_module(info.name)
        found += [c for _, c in inspect.getmembers(module, inspect.isclass)
                  if c.__module__ == info.name]
    return found


def test_every_object_with_a_memory_saves_it_through_the_one_protocol() -> None:
    from dpfdi.state import Stateful

    classes = product_classes()
    stateful = {c.__name__ for c in classes if isinstance(c, type) and (
        hasattr(c, "get_state") or hasattr(c, "set_state"))}
    # None keeps its memory through another pair of names.
    others = [c.__qualname__ for c in classes
              if any(callable(getattr(c, name, None)) for name in ("snapshot", "restore", "state"))]
    assert others == []
    for c in classes:
        if c.__name__ in stateful and c.__name__ != "Stateful":
            assert callable(getattr(c, "get_state", None)) and callable(
                getattr(c, "set_state", None)), c.__qualname__
    expected = {"MeanCusum", "VarianceCusum", "DriftGlr", "FreezeTest", "RangeCheck",
                "ResidualStream", "Monitor", "RecursiveLeastSquares", "OnlineIdentifier",
                "ProcessChangeDetector", "Tracker", "AlarmManager", "Supervisor", "Fleet"}
    assert expected <= stateful
    assert Stateful.__name__ in stateful


def test_the_supervisor_and_the_fleet_are_stateful_objects(model: object) -> None:
    from dpfdi.api import load_config
    from dpfdi.state import Stateful
    from dpfdi.supervisor.fleet import Fleet
    from dpfdi.supervisor.scheduler import Supervisor

    config = load_config()
    supervisor = Supervisor.from_config(config, model)  # type: ignore[arg-type]
    fleet = Fleet.from_config(config, {"": model}, ["T1", "T2"])  # type: ignore[dict-item]
    for thing in (supervisor, fleet, supervisor.alarms):
        assert isinstance(thing, Stateful)
        again = json.loads(json.dumps(thing.get_state()))
        thing.set_state(again)
        assert thing.get_state() == again
