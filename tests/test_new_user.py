"""What a new user hit: crashes, silent resumes and unclear messages of the command line."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from dpfdi import __version__
from dpfdi.cli import app
from dpfdi.identify import IdentifiedModel
from dpfdi.plant import Response
from dpfdi.sensors import measure, parse_fault
from dpfdi.sources import write_recording
from dpfdi.store.sqlite import Store

runner = CliRunner()


def dpfdi(*args: str | Path) -> tuple[int, str, str]:
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        result.exception)
    return result.exit_code, result.stdout, result.stderr


def refused(*args: str | Path) -> str:
    """The one line a refused command prints (exit status 2)."""
    code, out, err = dpfdi(*args)
    assert code == 2, (code, out, err)
    # Progress lines (every 5 s on a slow machine) may come before the error.
    lines = [line for line in err.strip().splitlines()
             if not re.match(r"\d+(/\d+)? samples", line)]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


@pytest.fixture(scope="module")
def files(
    tmp_path_factory: pytest.TempPathFactory, model: IdentifiedModel, supervision_run: Response
) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("new_user")
    paths = {"model": folder / "model.json", "a": folder / "a.csv", "b": folder / "b.csv"}
    model.save(paths["model"])
    table = measure(supervision_run, [parse_fault("ia_r:bias=200@120")], seed=21)
    write_recording(table.iloc[:400], paths["a"])
    write_recording(table.iloc[400:800], paths["b"])
    return paths


def test_a_store_of_another_kind_is_refused_in_one_line(tmp_path: Path) -> None:
    db = tmp_path / "vessel.db"
    assert dpfdi("run", "--source", "sim:step", "--duration", "20", "--db", db)[0] == 0
    line = refused("run", "--source", "sim:station", "--vessel", "--duration", "20", "--db", db)
    assert "holds the run of one system from sim:step" in line
    assert "another kind than this run of the thrusters T1, T2, T3, T4" in line


def test_a_store_refuses_another_source_and_names_both(
    files: dict[str, Path], tmp_path: Path
) -> None:
    db = tmp_path / "t.db"
    code, out, _ = dpfdi("run", "--source", f"csv:{files['a']}", "--model", files["model"],
                         "--db", db)
    assert code == 0 and out.startswith("400 samples (resumed after 0)")
    line = refused("run", "--source", f"csv:{files['b']}", "--model", files["model"],
                   "--db", db)
    assert str(files["a"].resolve()) in line and str(files["b"].resolve()) in line
    assert "head sha256" in line and "--resume" in line and "--new-run" in line
    with Store(db) as store:
        recorded = store.load_state("run")["identity"]
    assert recorded["path"] == str(files["a"].resolve())
    assert recorded["size"] == files["a"].stat().st_size
    assert set(recorded) >= {"head_sha256", "configuration", "models"}
    # The same file again resumes where it stopped: nothing is read twice.
    code, out, _ = dpfdi("run", "--source", f"csv:{files['a']}", "--model", files["model"],
                         "--db", db)
    assert code == 0 and out.startswith("400 samples (resumed after 400)")


def test_a_new_run_keeps_the_first_runs_records_and_reads_every_row(
    files: dict[str, Path], tmp_path: Path
) -> None:
    db = tmp_path / "t.db"
    dpfdi("run", "--source", f"csv:{files['a']}", "--model", files["model"], "--db", db)
    with Store(db) as store:
        first = [e.message for e in store.events()]
    code, out, _ = dpfdi("run", "--source", f"csv:{files['b']}", "--model", files["model"],
                         "--db", db, "--new-run")
    assert code == 0 and out.startswith("run 2: 400 samples (resumed after 0)")
    with Store(db) as store:
        events = [e.message for e in store.events()]
        assert store.load_state("run")["number"] == 2
    assert len(events) > len(first) and all(message in events for message in first)
    assert any(m.startswith("run 2 begins: the historian keeps one sample per signal and time")
               for m in events)


def test_resume_continues_with_a_different_source(files: dict[str, Path], tmp_path: Path) -> None:
    db = tmp_path / "t.db"
    dpfdi("run", "--source", f"csv:{files['a']}", "--model", files["model"], "--db", db)
    code, out, _ = dpfdi("run", "--source", f"csv:{files['b']}", "--model", files["model"],
                         "--db", db, "--resume")
    assert code == 0 and out.startswith("400 samples (resumed after 400)")
    refused("run", "--source", f"csv:{files['b']}", "--db", db, "--resume", "--new-run")


def test_another_model_is_another_input(
    files: dict[str, Path], model: IdentifiedModel, tmp_path: Path
) -> None:
    db = tmp_path / "t.db"
    dpfdi("run", "--source", f"csv:{files['a']}", "--model", files["model"], "--db", db)
    other = tmp_path / "other.json"
    data = model.to_dict()
    data["samples"] = int(data["samples"]) + 1
    other.write_text(json.dumps(data))
    line = refused("run", "--source", f"csv:{files['a']}", "--model", other, "--db", db)
    assert "(models differ)" in line


def test_a_binary_file_and_a_negative_duration_leave_no_store(tmp_path: Path) -> None:
    binary = tmp_path / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 8)
    db = tmp_path / "x.db"
    line = refused("run", "--source", f"csv:{binary}", "--db", db)
    assert "not a text file (expected UTF-8 CSV)" in line
    assert "--duration -5" in refused("run", "--source", "sim:step", "--duration", "-5",
                                      "--db", db)
    assert not db.exists()


def test_binary_data_after_a_text_head_is_one_line(tmp_path: Path) -> None:
    late = tmp_path / "late.csv"
    header = "time,sp_q,ia,ia_r,va,va_r,n,n_r\n"
    late.write_bytes(header.encode() + b"0,1,1,1,1,1,1,1\n" * 5_000 + b"\xff\xfe\x00" * 10)
    assert "not a text file" in refused("run", "--source", f"csv:{late}",
                                        "--db", tmp_path / "late.db")


@pytest.mark.parametrize(("arguments", "expected"), [
    (["--source", "sim:step", "--confirmation", "-1"], "--confirmation -1: expected 0 or more"),
    (["--source", "sim:step", "--duration", "0.01"], "--duration 0.01: no sample at 10 Hz"),
    (["--source", "sim:step", "--duration", "100", "--fault", "ia:bias=5@150"],
     "starts at 150 s, after the run's end (100 s)"),
    (["--source", "csv:run.csv", "--fault", "ia:bias=5@10"], "--fault: only for a sim: source"),
    (["--source", "csv:run.csv", "--duration", "10"], "--duration: only for a sim: source"),
    (["--source", "sim:step", "--weather", "rough"], "--weather: only with --vessel"),
])
def test_options_that_cannot_apply_are_refused(
    arguments: list[str], expected: str, tmp_path: Path
) -> None:
    assert expected in refused("run", *arguments, "--db", tmp_path / "x.db")
    assert not (tmp_path / "x.db").exists()


def test_simulate_refuses_no_sample_and_a_fault_after_the_end(tmp_path: Path) -> None:
    out = tmp_path / "x.csv"
    assert "no sample at 10 Hz" in refused("simulate", "--out", out, "--duration", "0.01")
    assert "after the run's end" in refused("simulate", "--out", out, "--duration", "10",
                                            "--fault", "n:bias=0.1@20")
    assert "--weather: only with --vessel" in refused("simulate", "--out", out, "--duration",
                                                      "10", "--weather", "calm")


def test_short_rows_are_counted_and_recorded(files: dict[str, Path], tmp_path: Path) -> None:
    lines = files["a"].read_text().splitlines()
    lines[5] = ",".join(lines[5].split(",")[:4])
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines) + "\n")
    db = tmp_path / "s.db"
    code, out, _ = dpfdi("run", "--source", f"csv:{short}", "--model", files["model"],
                         "--db", db)
    assert code == 0 and "1 data warning;" in out
    with Store(db) as store:
        warnings = [e.message for e in store.events(kind="warning")]
    assert warnings == [f"{short}: row 6 has 4 of the header's 8 fields; the missing cells "
                        "are no reading"]


@pytest.mark.parametrize(("spec", "expected"), [
    ("ia:bias=5@-5", "start '-5' is negative; a fault starts at 0 s or later"),
    ("ia:gain@3", "needs a value, e.g. ia:gain=1.1@3"),
    ("ia:gain=1@3", "gain 1 leaves the reading unchanged"),
    ("ia:bias=1@soon", "timing 'soon': expected START or START-END in seconds"),
])
def test_fault_messages_say_what_is_wrong(spec: str, expected: str, tmp_path: Path) -> None:
    assert expected in refused("simulate", "--out", tmp_path / "x.csv", "--fault", spec)


def test_writing_into_a_missing_folder_names_it(tmp_path: Path) -> None:
    line = refused("simulate", "--out", tmp_path / "nowhere" / "x.csv", "--duration", "1")
    assert line.endswith(f"the folder {tmp_path / 'nowhere'} does not exist")


def test_a_model_error_names_its_field(model: IdentifiedModel, tmp_path: Path) -> None:
    data = model.to_dict()
    data["samples"] = "many"
    path = tmp_path / "model.json"
    path.write_text(json.dumps(data))
    csv = tmp_path / "x.csv"
    dpfdi("simulate", "--out", csv, "--duration", "1")
    assert "field 'samples'" in refused("diagnose", csv, "--model", path)


def test_an_unknown_event_kind_lists_the_kinds(tmp_path: Path) -> None:
    db = tmp_path / "x.db"
    dpfdi("run", "--source", "sim:step", "--duration", "1", "--db", db)
    line = refused("events", "--db", db, "--kind", "bogus")
    assert "--kind 'bogus': expected one of state, evidence, verdict, alarm" in line


def test_version() -> None:
    code, out, _ = dpfdi("--version")
    assert code == 0 and out.strip() == f"dpfdi {__version__}"


def test_a_configuration_error_spells_out_the_other_problems(tmp_path: Path) -> None:
    path = tmp_path / "plant.toml"
    assert dpfdi("config", "init", path)[0] == 0
    path.write_text(path.read_text().replace('name = "va_r"', 'name = "va"'))
    line = refused("config", "check", path)
    shown = line.split("; ")
    assert line.endswith("(and 3 more problems)")
    assert "name: 'va' is also used by" in shown[0]
    assert "column: 'va' is also used by" in shown[1]
    assert "twin: unknown instrument 'va_r'" in shown[2]


def test_identify_one_thruster_of_a_vessels_recording(
    step_run: Response, model: IdentifiedModel, tmp_path: Path
) -> None:
    table = measure(step_run, seed=1)
    vessel = table[["time"]].copy()
    for name in ("T3", "T4"):
        for column in table.columns[1:]:
            vessel[f"{name}.{column}"] = table[column]
    csv = tmp_path / "vessel.csv"
    write_recording(vessel, csv)
    line = refused("identify", csv, "--out", tmp_path / "x.json")
    assert "a recording of the thrusters T3, T4" in line and "--thruster" in line
    assert "--thruster 'T9': " in refused("identify", csv, "--out", tmp_path / "x.json",
                                          "--thruster", "T9")
    out = tmp_path / "t3.json"
    code, printed, _ = dpfdi("identify", csv, "--out", out, "--thruster", "T3")
    assert code == 0 and printed.endswith(f"model written to {out}\n")
    assert IdentifiedModel.load(out).theta == pytest.approx(model.theta)


def test_a_recording_too_short_to_calibrate_is_one_line(tmp_path: Path) -> None:
    # A shift in the recording keeps a residual correlated: too few blocks to whiten it.
    csv = tmp_path / "short.csv"
    assert dpfdi("simulate", "--out", csv, "--duration", "300", "--seed", "2",
                 "--fault", "ia_r:bias=200@120")[0] == 0
    line = refused("identify", csv, "--out", tmp_path / "m.json")
    assert str(csv) in line and "identify on a longer, fault-free step test" in line
