"""Any plausible recording and configuration gives a result or one clean error, never a traceback.

Hypothesis draws recordings of the pump (truncated, with bad cells, frozen or scaled
columns, missing columns, irregular or repeated times) and configurations (noise,
false-alarm target, resampling) and feeds them to identify, diagnose and the supervisor
of ``dpfdi run``; every failure must be a :class:`~dpfdi.errors.DpfdiError`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import dpfdi
from dpfdi.configuration import example_config

BASE = dpfdi.simulate(example_config("pump"), duration=300.0, seed=5)
COLUMNS = [c for c in BASE.columns if c != "time"]


@st.composite
def recordings(draw: st.DrawFn) -> pd.DataFrame:
    """The pump's recording, damaged in the ways a real logger damages one."""
    length = draw(st.one_of(st.integers(0, 2100), st.just(len(BASE)), st.just(len(BASE))))
    table = BASE.iloc[:length].copy()
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3]))):
        kind = draw(st.sampled_from(["cell", "frozen", "scaled", "dropped", "time", "twin"]))
        present = [c for c in COLUMNS if c in table.columns]
        if table.empty or not present:
            break
        column = draw(st.sampled_from(present))
        row = draw(st.integers(0, len(table) - 1))
        if kind == "cell":
            value = draw(st.sampled_from([np.nan, np.inf, -1e300, 0.0]))
            table.iloc[row, table.columns.get_loc(column)] = value
        elif kind == "frozen":
            table[column] = table[column].iloc[row]
        elif kind == "scaled":
            table[column] = table[column] * draw(st.floats(-10.0, 10.0))
        elif kind == "dropped":
            table = table.drop(columns=[column])
        elif kind == "time":
            step = draw(st.sampled_from([0.0, -0.1, 0.2, 3.0]))
            table.iloc[row:, 0] = table["time"].iloc[row:] + step
        elif kind == "twin" and {"t1", "t2"} <= set(table.columns):
            table["t2"] = table["t1"]  # twins that read exactly the same
    return table


@st.composite
def configurations(draw: st.DrawFn) -> dpfdi.PlantConfig:
    data = example_config("pump").model_dump(by_alias=True)
    for instrument in data["instruments"]:
        if instrument.get("twin") is None and draw(st.booleans()):
            instrument["noise"] = draw(st.sampled_from([0.0, 1e-9, instrument["noise"] * 10]))
    data["detection"]["false_alarms_per_day"] = draw(st.sampled_from([1e-6, 0.011, 100.0]))
    if draw(st.booleans()):
        data["recording"] = {"resample": True, "largest_gap": draw(st.sampled_from([0.5, 5.0]))}
    return dpfdi.PlantConfig.model_validate(data)


def _clean(call: object, *arguments: object) -> object:
    """The call's result, or None after a clean error; anything else fails the test."""
    try:
        return call(*arguments)  # type: ignore[operator]
    except dpfdi.DpfdiError as error:
        assert "\n" not in str(error) and str(error)
        return None


#: Examples per run: few, to keep the suite fast; DPFDI_PROPERTY_EXAMPLES=200 searches longer.
EXAMPLES = int(os.environ.get("DPFDI_PROPERTY_EXAMPLES", "12"))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.data_too_large])
@given(recording=recordings(), config=configurations())
def test_identify_diagnose_and_run_end_in_a_result_or_a_clean_error(
    recording: pd.DataFrame, config: dpfdi.PlantConfig, tmp_path_factory: object
) -> None:
    folder: Path = tmp_path_factory.mktemp("property")  # type: ignore[attr-defined]
    path = folder / "recording.csv"
    recording.to_csv(path, index=False, float_format="%.10g")
    model = _clean(dpfdi.identify, path, config)
    if model is None:
        return
    event("identified")
    verdict = _clean(dpfdi.diagnose, path, model, config)
    assert verdict is None or verdict.status in ("healthy", "isolated", "ambiguous")
    event(f"diagnosed: {verdict.status if verdict is not None else 'refused'}")
    supervisor = _clean(dpfdi.Supervisor.from_config, config, model)
    if supervisor is None:
        return
    event("supervised")
    names = [c for c in recording.columns if c != "time"]
    for time, *values in recording.iloc[:300].itertuples(index=False):
        events = _clean(supervisor.update, float(time), dict(zip(names, values, strict=True)))
        if events is None:
            break
