"""Trends from the 1 Hz historian: an instrument, its twin and the validated value, and each
residual test's statistic as a fraction of its threshold."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import HTMLResponse

from dpfdi.hmi.charts import Line, line_chart
from dpfdi.hmi.context import Station, station
from dpfdi.hmi.views import pair_names, sources, trend
from dpfdi.supervisor.historian import SENSOR_PREFIX, TEST_PREFIX

router = APIRouter()

#: The windows offered [s].
WINDOWS = (60, 300, 900, 3600, 14400)

TESTS = ("mean", "variance", "drift")

#: Test levels above this many thresholds are drawn at it (the chart keeps 0…1 readable).
CEILING = 3.0


@router.get("/trends", response_class=HTMLResponse)
def trends_page(
    request: Request, hmi: Annotated[Station, Depends(station)],
    source: str | None = None, sensor: str | None = None,
    window: Annotated[float, Query(gt=0, le=7 * 86400)] = 300.0,
) -> HTMLResponse:
    """The chosen instrument's trend and the tests' levels over the last ``window`` s."""
    system = hmi.system
    instruments = list(system.instruments)
    chosen_sensor = sensor or (instruments[0] if instruments else "")
    if chosen_sensor not in instruments:
        raise HTTPException(404, f"no instrument {chosen_sensor!r}; instruments: "
                                 f"{', '.join(instruments)}")
    sensor = chosen_sensor
    variable = next((v for v, members in system.variables.items() if sensor in members), None)
    members = system.variables.get(variable, (sensor,)) if variable else (sensor,)
    twin = system.twins.get(sensor) or next((m for m in members if m != sensor), None)
    with hmi.store() as store:
        names = sources(store)
        chosen = source or (names[0] if names else "")
        if names and chosen not in names:
            raise HTTPException(404, f"no thruster {chosen!r}; thrusters: {', '.join(names)}")
        wanted = [SENSOR_PREFIX + sensor] + ([SENSOR_PREFIX + twin] if twin else [])
        wanted += [variable] if variable else []
        residuals = [f"pair:{p}" for p in pair_names([g.name for g in system.groups])]
        residuals = [f"twins:{'|'.join(sorted(k))}" for k in
                     sorted({tuple(sorted((a, b))) for a, b in system.twins.items()})] + residuals
        wanted += [f"{TEST_PREFIX}{r}:{t}" for r in residuals for t in TESTS]
        series, now = trend(store, chosen, wanted, window)
    unit = hmi.units.get(sensor, "")
    lines = [Line(sensor, *series[SENSOR_PREFIX + sensor], "main")]
    if twin:
        lines.append(Line(f"{twin} (twin)", *series[SENSOR_PREFIX + twin], "twin"))
    if variable:
        lines.append(Line(f"{variable} (validated)", *series[variable], "validated"))
    instrument_chart = line_chart(lines, unit=unit, title=f"{chosen} {sensor}",
                                  chart_id="instrument-trend")
    test_charts = []
    for residual in residuals:
        test_lines = []
        for test in TESTS:
            times, values = series[f"{TEST_PREFIX}{residual}:{test}"]
            test_lines.append(Line(test, times, [min(v, CEILING) for v in values], test))
        kind, _, pair = residual.partition(":")
        test_charts.append(line_chart(
            test_lines, limit=1.0, title=f"{'twins' if kind == 'twins' else 'pair'} {pair}: "
            f"statistic / threshold (drawn up to {CEILING:g})", chart_id=f"test-{residual}"))
    return hmi.render(request, "trends", live=True, header="parts/trend_form.html",
                      sources=names, source=chosen, sensor=sensor,
                      instruments=instruments, window=window, windows=WINDOWS, now=now,
                      instrument_chart=instrument_chart, test_charts=test_charts)
