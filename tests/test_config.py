"""Configuration files: the shipped thruster, malformed files.

The shipped thruster is the paper's, and each malformed file is refused in one line naming
the file, the field as it is written in the file and what was expected, so that the engineer
editing it can fix it without reading a traceback.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
from typer.testing import CliRunner

from dpfdi.cli_config import config_app, summary_lines
from dpfdi.configuration import (
    EXAMPLES,
    THRUSTER,
    PlantConfig,
    default_config,
    example_config,
    example_text,
    load_config,
)
from dpfdi.detect.settings import DAY
from dpfdi.errors import ConfigError
from dpfdi.filters import GaussianSmoother
from dpfdi.redundancy import ThrusterActive, ThrusterReactive
from dpfdi.redundancy.expression_function import ExpressionFunction
from dpfdi.sensors import COLUMNS, DEFAULT_INSTRUMENTS
from dpfdi.supervisor.alarms import Priority
from dpfdi.supervisor.options import TrackingOptions

#: A valid configuration the malformed cases below are made from, one edit each.
BASE = """\
instruments = [
    { name = "ia", unit = "A", noise = 10.0, valid_range = [-6000.0, 6000.0], twin = "ia_r" },
    { name = "ia_r", unit = "A", valid_range = [-6000.0, 6000.0], twin = "ia" },
    { name = "va", unit = "V", noise = 2.5, valid_range = [-1400.0, 1400.0], twin = "va_r" },
    { name = "va_r", unit = "V", noise = 2.5, valid_range = [-1400.0, 1400.0], twin = "va" },
    { name = "n", unit = "rev/s", noise = 0.005, valid_range = [-3.5, 3.5] },
]
groups = [
    { name = "MVa", function = "active", sensors = { current = "ia", voltage = "va" } },
    { name = "MVr", function = "reactive", sensors = { speed = "n" } },
    { name = "MVa'", function = "active", sensors = { current = "ia_r", voltage = "va_r" } },
]

[system]
name = "test thruster"

[functions.active]
expression = "smooth(voltage*current) - r*smooth(current**2)"
inputs = ["current", "voltage"]
parameters = ["r"]

[functions.reactive]
builtin = "thruster.reactive"

[detection]
false_alarms_per_day = 0.5
horizon = 60.0

[alarms.priorities]
range = "low"
"""


#: The line of ``horizon`` in :data:`BASE`, where the syntax-error cases break the file.
HORIZON_LINE = BASE.splitlines().index("horizon = 60.0") + 1


def write(tmp_path: Path, text: str, name: str = "plant.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def edited(old: str, new: str) -> str:
    assert old in BASE, f"the base configuration has no {old!r} to edit"
    return BASE.replace(old, new, 1)


# --- the shipped configurations -------------------------------------------------------


def test_the_shipped_default_is_the_paper_thruster() -> None:
    system = default_config().system()
    assert system.name == THRUSTER.name
    assert {name: type(f) for name, f in system.functions.items()} == {
        "active": ThrusterActive, "reactive": ThrusterReactive
    }
    assert system.groups == THRUSTER.groups
    assert dict(system.twins) == dict(THRUSTER.twins)
    assert system.parameter_names == THRUSTER.parameter_names
    assert system.instruments == THRUSTER.instruments


def test_the_shipped_default_describes_the_thruster_instruments_and_targets() -> None:
    config = default_config()
    assert config.columns() == COLUMNS
    noise = {instrument.name: instrument.noise for instrument in DEFAULT_INSTRUMENTS}
    assert {i.name: i.noise for i in config.instruments} == noise
    units = {i.name: (i.unit, i.range, i.quantum, i.twin) for i in config.instruments}
    assert units["sp_q"] == ("N·m", (-400_000.0, 400_000.0), 0.0, None)
    assert units["ia_r"] == ("A", (-6000.0, 6000.0), 0.0, "ia")
    assert units["va"] == ("V", (-1400.0, 1400.0), 0.0, "va_r")
    assert units["n_r"] == ("rev/s", (-3.5, 3.5), 0.0, "n")
    settings = config.detection()
    assert settings.false_alarm_interval == pytest.approx(90 * DAY, rel=1e-12)
    assert settings.run_length is None and settings.horizon == 240.0
    assert settings.unmeasured_load
    assert config.priorities == {
        "sensor_fault": Priority.HIGH, "communication_loss": Priority.HIGH,
        "range": Priority.MEDIUM, "process_change": Priority.LOW, "reconfigured": Priority.LOW,
    }
    assert config.communication_timeout == 2.0
    assert config.plant.sample_rate == 10.0


@pytest.mark.parametrize("name", EXAMPLES)
def test_every_example_loads_from_a_file_as_users_write_it(tmp_path: Path, name: str) -> None:
    path = write(tmp_path, example_text(name))
    assert load_config(path) == example_config(name)


def test_defaults_of_optional_fields() -> None:
    config = PlantConfig.from_toml_text(BASE, "base.toml")
    assert config.plant.sample_rate == 10.0 and config.plant.description == ""
    assert [i.column for i in config.instruments] == ["ia", "ia_r", "va", "va_r", "n"]
    assert config.instruments[1].noise is None and config.instruments[1].sample_rate is None
    assert (config.priorities["range"], config.priorities["sensor_fault"]) == ("low", "high")
    assert config.communication_timeout == 2.0
    settings = config.detection()
    assert (settings.false_alarm_interval, settings.horizon) == (pytest.approx(2 * DAY), 60.0)
    system = config.system()
    # Every declared noise is used, a twin's too; ia_r declares none: its twin's difference.
    assert dict(system.noise) == {"ia": 10.0, "va": 2.5, "va_r": 2.5, "n": 0.005}
    assert isinstance(system.functions["active"], ExpressionFunction)
    assert system.parameter_names[0] == "active.r"


def test_arl0_target_and_renamed_columns() -> None:
    text = edited("false_alarms_per_day = 0.5", "arl0 = 1e5")
    text = text.replace('name = "n",', 'name = "n", column = "ns=2;s=Thruster1.Speed",')
    config = PlantConfig.from_toml_text(text, "opc.toml")
    assert config.detection().run_length == 1e5
    assert config.columns()[-1] == "ns=2;s=Thruster1.Speed"
    table = pd.DataFrame({"time": [0.0], "ns=2;s=Thruster1.Speed": [1.0]})
    assert list(config.readings(table).columns) == ["time", "n"]


# --- every malformed file is refused, naming the file and the field --------------------

EXPRESSION = 'expression = "smooth(voltage*current) - r*smooth(current**2)"'
MALFORMED = {
    "unknown table": ("[alarms.priorities]", "[extra]\nx = 1\n[alarms.priorities]",
                      "extra", "unknown field 'extra'; the allowed fields are system, "),
    "unknown instrument field": ('name = "va",', 'name = "va", noize = 2.0,',
                                 "instruments[3].noize", "allowed fields are name, column"),
    "unknown priority": ('range = "low"', 'range = "low"\nsensorfault = "high"',
                         "alarms.priorities.sensorfault", "unknown field 'sensorfault'"),
    "text for a number": ("noise = 10.0", 'noise = "ten"', "instruments[1].noise",
                          "valid number, got 'ten'"),
    "number written as text": ('name = "test thruster"', 'name = "x"\nsample_rate = "10"',
                               "system.sample_rate", "valid number, got '10'"),
    "boolean for a number": ("noise = 0.005", "noise = 0.005, quantum = true",
                             "instruments[5].quantum", "valid number, got True"),
    "text in a range": ("valid_range = [-3.5, 3.5]", 'valid_range = [-3.5, "x"]',
                        "instruments[5].valid_range[2]", "valid number"),
    "three bounds": ("valid_range = [-3.5, 3.5]", "valid_range = [-3.5, 0.0, 3.5]",
                     "instruments[5].valid_range", "at most 2 items"),
    "low above high": ("valid_range = [-3.5, 3.5]", "valid_range = [3.5, -3.5]",
                       "instruments[5].valid_range", "low 3.5 must be below high -3.5"),
    "empty range": ("valid_range = [-3.5, 3.5]", "valid_range = [1.0, 1.0]",
                    "instruments[5].valid_range", "low 1 must be below high 1"),
    "negative noise": ("noise = 0.005", "noise = -0.005", "instruments[5].noise",
                       "greater than or equal to 0"),
    "nan noise": ("noise = 0.005", "noise = nan", "instruments[5].noise", "finite number"),
    "no noise and no twin": ("noise = 0.005, ", "", "instruments[5].noise",
                             "required for an instrument without a twin"),
    "missing unit": ('unit = "V", ', "", "instruments[3].unit",
                     "required field is missing"),
    "missing table": ('[system]\nname = "test thruster"\n', "", "system",
                      "missing the [system] table"),
    "bad priority": ('range = "low"', 'range = "urgent"', "alarms.priorities.range",
                     "'high', 'medium', 'low' or 'diagnostic', got 'urgent'"),
    "unknown instrument in a group": ('voltage = "va_r"', 'voltage = "vb"',
                                      "groups[3].sensors.voltage", "unknown instrument 'vb'"),
    "input the function lacks": ('sensors = { current = "ia", voltage = "va" }',
                                 'sensors = { current = "ia", voltage = "va", torque = "n" }',
                                 "groups[1].sensors.torque",
                                 "function 'active' has no input 'torque'"),
    "input missing": ('sensors = { current = "ia", voltage = "va" }',
                      'sensors = { current = "ia" }', "groups[1].sensors",
                      "function 'active' also needs the input voltage"),
    "instrument read twice": ('sensors = { current = "ia", voltage = "va" }',
                              'sensors = { current = "ia", voltage = "ia" }',
                              "groups[1].sensors", "reads ia for more than one input"),
    "unknown function": ('function = "reactive"', 'function = "reactiv"', "groups[2].function",
                         "unknown function 'reactiv'; the functions are active, reactive"),
    "unused function": ("[functions.reactive]",
                        '[functions.spare]\nbuiltin = "thruster.active"\n[functions.reactive]',
                        "functions.spare", "no group evaluates this function"),
    "unknown twin": ('twin = "ia_r"', 'twin = "ib"', "instruments[1].twin",
                     "unknown instrument 'ib'"),
    "twins not mutual": ('twin = "va_r"', 'twin = "ia_r"', "instruments[3].twin",
                         "twins must name each other, but 'ia_r' names 'ia'"),
    "own twin": ('twin = "va_r"', 'twin = "va"', "instruments[3].twin",
                 "cannot be its own twin"),
    "duplicate instrument": ('name = "va_r"', 'name = "va"', "instruments[4].name",
                             "'va' is also used by instruments[3]"),
    "duplicate group": ('name = "MVa\'"', 'name = "MVa"', "groups[3].name",
                        "'MVa' is also used by groups[1]"),
    "forbidden construct": (EXPRESSION, 'expression = "current.real"',
                            "functions.active.expression", "uses attribute access"),
    "call of a builtin": (EXPRESSION, "expression = \"__import__('os')\"",
                          "functions.active.expression", "unknown function '__import__'"),
    "not linear": (EXPRESSION, 'expression = "smooth(voltage*current) - r**2*smooth(current)"',
                   "functions.active.expression", "is not linear in its parameters r"),
    "misspelt input": (EXPRESSION, 'expression = "smooth(voltage*curent) - r*smooth(current)"',
                       "functions.active.expression", "did you mean 'current'?"),
    "unused parameter": ('parameters = ["r"]', 'parameters = ["r", "k"]',
                         "functions.active.expression", "does not use the declared parameter k"),
    "parameter twice": ('parameters = ["r"]', 'parameters = ["r", "r"]',
                        "functions.active.parameters", "r declared twice"),
    "bad input name": ('inputs = ["current", "voltage"]', 'inputs = ["current", "2x"]',
                       "functions.active.inputs[2]", "should match pattern"),
    "no inputs": ('inputs = ["current", "voltage"]\n', "", "functions.active.inputs",
                  "an expression needs its input roles"),
    "builtin and expression": ('builtin = "thruster.reactive"',
                               'builtin = "thruster.reactive"\nexpression = "speed"',
                               "functions.reactive", "not both"),
    "neither builtin nor expression": ('builtin = "thruster.reactive"', "",
                                       "functions.reactive", "not neither"),
    "inputs of a builtin": ('builtin = "thruster.reactive"',
                            'builtin = "thruster.reactive"\ninputs = ["speed"]',
                            "functions.reactive.inputs", "fixes its inputs (speed)"),
    "unknown builtin": ('builtin = "thruster.reactive"', 'builtin = "thruster.propeller"',
                        "functions.reactive.builtin", "got 'thruster.propeller'"),
    "both targets": ("false_alarms_per_day = 0.5", "false_alarms_per_day = 0.5\narl0 = 1e5",
                     "detection", "give either false_alarms_per_day or arl0, not both"),
    "no target": ("false_alarms_per_day = 0.5", "", "detection", "one is required"),
    "zero horizon": ("horizon = 60.0", "horizon = 0", "detection.horizon", "greater than 0"),
    "thruster listed twice": ("[alarms.priorities]",
                              '[vessel]\nthrusters = ["T1", "T1"]\n[alarms.priorities]',
                              "vessel.thrusters", "thruster 'T1' is listed twice"),
    "no thrusters": ("[alarms.priorities]", "[vessel]\nthrusters = []\n[alarms.priorities]",
                     "vessel.thrusters", "at least 1 item"),
    "negative adaptation": ("[alarms.priorities]",
                            "[tracking]\nadaptation_time = -1\n[alarms.priorities]",
                            "tracking.adaptation_time", "greater than or equal to 0"),
    "unknown tracking field": ("[alarms.priorities]",
                               "[tracking]\nforget = 0.9\n[alarms.priorities]",
                               "tracking.forget", "unknown field 'forget'"),
    "probability as text": ("[alarms.priorities]",
                            '[tracking]\nfalse_alarm = "rare"\n[alarms.priorities]',
                            "tracking.false_alarm", "valid number, got 'rare'"),
}


@pytest.mark.parametrize("case", MALFORMED, ids=str)
def test_a_malformed_file_is_refused_naming_file_and_field(tmp_path: Path, case: str) -> None:
    old, new, field, expected = MALFORMED[case]
    path = write(tmp_path, edited(old, new))
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: {field}: "), message
    assert expected in message
    assert "\n" not in message


def test_fewer_than_three_groups_are_refused(tmp_path: Path) -> None:
    third = next(line for line in BASE.splitlines(keepends=True) if "MVa'" in line)
    path = write(tmp_path, edited(third, ""))
    with pytest.raises(ConfigError, match=r"plant.toml: groups: isolating a faulty group needs "
                                          r"at least 3 groups, got 2$"):
        load_config(path)


def test_the_count_of_further_problems_is_given(tmp_path: Path) -> None:
    path = write(tmp_path, edited('name = "va_r"', 'name = "va"'))
    with pytest.raises(ConfigError, match=r"instruments\[4\]\.name: .*\(and \d+ more problems\)$"):
        load_config(path)


def test_a_toml_syntax_error_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, edited("horizon = 60.0", "horizon = "))
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert str(caught.value) == (
        f"{path}: line {HORIZON_LINE}, column 11: invalid TOML: Invalid value"
    )


@pytest.mark.parametrize(
    ("content", "expected"),
    [(None, "file not found"), (b"\xff\xfe\x00", "not a text file")],
)
def test_an_unreadable_file_is_refused(
    tmp_path: Path, content: bytes | None, expected: str
) -> None:
    path = tmp_path / "plant.toml"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ConfigError, match=f"^{path}: {expected}"):
        load_config(path)


# --- expression functions -------------------------------------------------------------


def test_regressors_follow_the_declared_parameter_order() -> None:
    function = ExpressionFunction("b*x + 2*a*y + x*y", ["x", "y"], ["b", "a"])
    x, y = np.linspace(1.0, 2.0, 30), np.linspace(3.0, 1.0, 30)
    constant, regressors = function.terms({"x": x, "y": y}, GaussianSmoother())
    assert function.roles == ("x", "y") and function.parameters == ("b", "a")
    np.testing.assert_allclose(constant, x * y)
    np.testing.assert_allclose(regressors, np.column_stack([x, 2 * y]))
    value = function.evaluate({"x": x, "y": y}, np.array([3.0, 0.5]), GaussianSmoother())
    np.testing.assert_allclose(value, 3 * x + y + x * y)
    constant, regressors = ExpressionFunction("smooth(x)", ["x"]).terms(
        {"x": np.ones(30)}, GaussianSmoother()
    )
    assert regressors.shape == (30, 0)  # no parameters: no regressors
    np.testing.assert_allclose(constant, 1.0)


# --- the command line -----------------------------------------------------------------


@pytest.fixture
def cli() -> typer.Typer:
    app = typer.Typer()
    app.add_typer(config_app, name="config")
    return app


@pytest.mark.parametrize("example", EXAMPLES)
def test_init_writes_the_shipped_file_and_check_accepts_it(
    tmp_path: Path, cli: typer.Typer, example: str
) -> None:
    path = tmp_path / f"{example}.toml"
    runner = CliRunner()
    result = runner.invoke(cli, ["config", "init", str(path), "--example", example])
    assert result.exit_code == 0, result.stderr
    assert path.read_text(encoding="utf-8") == example_text(example)
    result = runner.invoke(cli, ["config", "check", str(path)])
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == f"{path}: valid"
    assert lines[1:] == summary_lines(example_config(example))


def test_check_summarises_the_thruster(tmp_path: Path, cli: typer.Typer) -> None:
    path = tmp_path / "thruster.toml"
    CliRunner().invoke(cli, ["config", "init", str(path)])
    result = CliRunner().invoke(cli, ["config", "check", str(path)])
    assert result.stdout.splitlines()[1:7] == [
        "system: DP thruster, 10 Hz",
        "instruments (7): sp_q, ia, ia_r, va, va_r, n, n_r",
        "functions (2): active (thruster.active), reactive (thruster.reactive)",
        "groups (4): MVa: active(ia, va), MVr: reactive(n), MVa': active(ia_r, va_r), "
        "MVr': reactive(n_r)",
        "twins (3): ia = ia_r, n = n_r, va = va_r",
        "detection: one false alarm per 90 days, horizon 240 s",
    ]
    report = result.stdout.splitlines()[8:]
    assert [line.split(":")[0].strip() for line in report] == [
        "ia", "va", "n", "ia_r", "va_r", "n_r", "sp_q"]
    assert all("not detectable" not in line for line in report[:6])
    assert "sp_q: not detectable" in report[6]


def test_check_summarises_the_vessel_and_the_tracking(tmp_path: Path, cli: typer.Typer) -> None:
    path = tmp_path / "vessel.toml"
    CliRunner().invoke(cli, ["config", "init", str(path)])
    path.write_text(path.read_text(encoding="utf-8") + '\n[vessel]\nthrusters = ["T1", "T2"]\n'
                    "[tracking]\nadaptation_time = 300.0\n", encoding="utf-8")
    result = CliRunner().invoke(cli, ["config", "check", str(path)])
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "vessel: thrusters T1, T2 (columns T1.<column> …)" in lines
    assert ("on-line identification: adapted over 300 s, memory 1800 s, process change at "
            "0.001 held 180 s") in lines
    assert load_config(path).tracking_options() == TrackingOptions(adaptation_time=300.0)


def test_init_refuses_to_overwrite_without_force(tmp_path: Path, cli: typer.Typer) -> None:
    path = write(tmp_path, "# mine\n")
    runner = CliRunner()
    result = runner.invoke(cli, ["config", "init", str(path)])
    assert result.exit_code == 2
    assert result.stderr == f"error: {path}: already exists; use --force to overwrite it\n"
    assert path.read_text(encoding="utf-8") == "# mine\n"
    result = runner.invoke(cli, ["config", "init", str(path), "--force", "--example", "pump"])
    assert result.exit_code == 0
    assert path.read_text(encoding="utf-8") == example_text("pump")


def test_init_refuses_an_unknown_example(tmp_path: Path, cli: typer.Typer) -> None:
    path = tmp_path / "plant.toml"
    result = CliRunner().invoke(cli, ["config", "init", str(path), "--example", "boiler"])
    assert result.exit_code == 2
    assert result.stderr == (
        "error: --example: unknown 'boiler'; expected one of thruster, pump\n"
    )
    assert not path.exists()


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('voltage = "va_r"', 'voltage = "vb"', "groups[3].sensors.voltage: unknown instrument"),
        ("horizon = 60.0", "horizon = ", f"line {HORIZON_LINE}, column 11: invalid TOML"),
    ],
)
def test_check_prints_one_error_line_and_exits_2(
    tmp_path: Path, cli: typer.Typer, old: str, new: str, expected: str
) -> None:
    path = write(tmp_path, edited(old, new))
    result = CliRunner().invoke(cli, ["config", "check", str(path)])
    assert result.exit_code == 2
    assert result.stdout == ""
    assert result.stderr.startswith(f"error: {path}: {expected}")
    assert result.stderr.count("\n") == 1 and result.stderr.endswith("\n")


def test_check_of_a_missing_file(tmp_path: Path, cli: typer.Typer) -> None:
    result = CliRunner().invoke(cli, ["config", "check", str(tmp_path / "none.toml")])
    assert result.exit_code == 2
    assert result.stderr == f"error: {tmp_path / 'none.toml'}: file not found\n"


def test_entries_are_counted_from_one_as_in_the_file(tmp_path: Path) -> None:
    """The first [[instruments]] of the file is instruments[1] in a message."""
    path = write(tmp_path, example_text("thruster").replace('name = "sp_q"', 'name = "sp q"', 1))
    with pytest.raises(ConfigError, match=r"instruments\[1\]\.name"):
        load_config(path)
