"""The command-line tool end to end, in real processes, and its handling of bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def dpfdi(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dpfdi", *map(str, args)],
        capture_output=True, text=True, timeout=1200, check=False,
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("cli")
    paths = {
        "step": folder / "step.csv",
        "faulty": folder / "faulty.csv",
        "healthy": folder / "healthy.csv",
        "model": folder / "model.json",
    }
    result = dpfdi("simulate", "--out", paths["step"], "--duration", "600", "--seed", "1")
    assert result.returncode == 0, result.stderr
    result = dpfdi(
        "simulate", "--out", paths["faulty"], "--duration", "300", "--seed", "2",
        "--fault", "va_r:gain=1.05@90",
    )
    assert result.returncode == 0, result.stderr
    result = dpfdi("simulate", "--out", paths["healthy"], "--profile", "station",
                   "--duration", "600", "--seed", "3")
    assert result.returncode == 0, result.stderr
    result = dpfdi("identify", paths["step"], "--out", paths["model"])
    assert result.returncode == 0, result.stderr
    return paths


def test_simulate_writes_the_documented_header(files: dict[str, Path]) -> None:
    header = files["step"].read_text().splitlines()[0]
    assert header == "time,sp_q,ia,ia_r,va,va_r,n,n_r"
    assert len(files["step"].read_text().splitlines()) == 6001


def test_diagnose_json_isolates_the_injected_fault(files: dict[str, Path]) -> None:
    result = dpfdi("diagnose", files["faulty"], "--model", files["model"], "--json")
    assert result.returncode == 0, result.stderr
    verdict = json.loads(result.stdout)
    assert verdict["status"] == "isolated"
    assert verdict["faulty_device"] == "va_r" and verdict["faulty_group"] == "MVa'"
    assert verdict["groups"] == ["MVa", "MVr", "MVa'", "MVr'"]
    assert verdict["matrix"] == [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]
    assert 90.0 <= verdict["detected_at"] < 110.0


def test_diagnose_reports_healthy_station_keeping(files: dict[str, Path]) -> None:
    result = dpfdi("diagnose", files["healthy"], "--model", files["model"], "--json")
    verdict = json.loads(result.stdout)
    assert verdict["status"] == "healthy" and verdict["detected_at"] is None


def test_diagnose_prints_a_readable_verdict(files: dict[str, Path]) -> None:
    result = dpfdi("diagnose", files["faulty"], "--model", files["model"])
    assert result.returncode == 0
    assert "faulty device va_r" in result.stdout and "MVa'" in result.stdout


def test_demo_json_reproduces_table_ii() -> None:
    result = dpfdi("demo", "--json")
    assert result.returncode == 0, result.stderr
    verdict = json.loads(result.stdout)
    assert verdict["matrix"] == [[1, 1, 0, 1], [1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 0, 1]]
    assert (verdict["faulty_group"], verdict["faulty_device"]) == ("MVa'", "ia_r")
    assert verdict["status"] == "isolated"


def corrupt(source: Path, target: Path, row: int, column: str, value: str) -> Path:
    lines = source.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row - 1].split(",")
    cells[header.index(column)] = value
    lines[row - 1] = ",".join(cells)
    target.write_text("\n".join(lines) + "\n")
    return target


@pytest.mark.parametrize(
    ("row", "column", "value", "message"),
    [
        (7, "ia", "abc", "row 7, column 'ia': 'abc' is not a number"),
        (12, "n_r", "nan", "row 12, column 'n_r': NaN"),
        (30, "va", "", "row 30, column 'va': empty cell"),
        (40, "time", "1.0", "row 40, column 'time': time 1 does not increase"),
    ],
)
def test_bad_cells_give_one_line_naming_file_row_and_column(
    files: dict[str, Path], tmp_path: Path, row: int, column: str, value: str, message: str
) -> None:
    bad = corrupt(files["faulty"], tmp_path / "bad.csv", row, column, value)
    for command in (("diagnose", bad, "--model", files["model"]), ("identify", bad, "--out",
                                                                     tmp_path / "m.json")):
        result = dpfdi(*command)
        assert result.returncode == 2
        assert result.stderr.count("\n") == 1, result.stderr
        assert str(bad) in result.stderr and message in result.stderr
        assert "Traceback" not in result.stderr


def test_missing_column_and_empty_file(files: dict[str, Path], tmp_path: Path) -> None:
    lines = files["faulty"].read_text().splitlines()
    no_speed = tmp_path / "no_speed.csv"
    no_speed.write_text("\n".join(",".join(line.split(",")[:-1]) for line in lines) + "\n")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    header_only = tmp_path / "header.csv"
    header_only.write_text(lines[0] + "\n")
    cases = [
        (no_speed, "row 1: missing column 'n_r'"),
        (empty, "file is empty"),
        (header_only, "no data rows"),
        (tmp_path / "absent.csv", "file not found"),
    ]
    for path, message in cases:
        result = dpfdi("diagnose", path, "--model", files["model"])
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert result.stderr.count("\n") == 1


def test_unreadable_model_file(files: dict[str, Path], tmp_path: Path) -> None:
    broken = tmp_path / "model.json"
    broken.write_text("{ this is not json")
    result = dpfdi("diagnose", files["faulty"], "--model", broken)
    assert result.returncode == 2
    assert str(broken) in result.stderr and "invalid JSON" in result.stderr
    assert result.stderr.count("\n") == 1


def test_bad_fault_specification_is_a_usage_error(tmp_path: Path) -> None:
    result = dpfdi("simulate", "--out", tmp_path / "x.csv", "--fault", "ia:bias@10")
    assert result.returncode == 2 and "needs a value" in result.stderr
    assert not (tmp_path / "x.csv").exists()


def test_wrong_sample_rate_is_refused(files: dict[str, Path], tmp_path: Path) -> None:
    slow = tmp_path / "slow.csv"
    assert dpfdi("simulate", "--out", slow, "--duration", "60", "--rate", "5").returncode == 0
    result = dpfdi("diagnose", slow, "--model", files["model"])
    assert result.returncode == 2 and "expected uniform sampling every 0.1 s" in result.stderr


def test_simulate_the_vessel_writes_columns_prefixed_by_thruster(tmp_path: Path) -> None:
    out = tmp_path / "vessel.csv"
    result = dpfdi("simulate", "--vessel", "--out", out, "--duration", "60",
                   "--fault", "T2.n:bias=0.05@30")
    assert result.returncode == 0, result.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert header[0] == "time" and len(header) == 1 + 4 * 7
    assert header[1:8] == ["T1.sp_q", "T1.ia", "T1.ia_r", "T1.va", "T1.va_r", "T1.n", "T1.n_r"]
    bad = dpfdi("simulate", "--vessel", "--out", out, "--fault", "n:bias=1@3")
    assert bad.returncode == 2 and "name its thruster" in bad.stderr
