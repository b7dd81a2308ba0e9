"""Command line: output formats and user errors (exit status 2, one line, no traceback)."""

import json
import subprocess
import sys

import pytest

from ride_jax import _paper
from ride_jax._cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_modes_json_exact_keys_sorted(capsys):
    code, out, _ = run_cli(capsys, "modes", "--json")
    assert code == 0
    data = json.loads(out)
    assert list(data) == ["modes"]
    rows = data["modes"]
    assert len(rows) == 10
    assert all(
        set(r) == {"label", "frequency_hz", "damped_frequency_hz", "damping_ratio"} for r in rows
    )
    freqs = [r["frequency_hz"] for r in rows]
    assert freqs == sorted(freqs)
    head = next(r for r in rows if r["label"] == "head")
    assert head["frequency_hz"] == pytest.approx(8.0433, rel=5e-4)


def test_modes_set_changes_the_vehicle(capsys):
    _, out, _ = run_cli(
        capsys,
        "modes",
        "--json",
        "--set",
        "k_seat=26000",
        "--set",
        "k_susp=15000,15000,20000,20000",
    )
    seat = next(r for r in json.loads(out)["modes"] if r["label"] == "seat")
    assert seat["frequency_hz"] > 10.0  # stiffer seat, higher seat mode


def test_reproduce_json_and_files(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "reproduce", "--out", str(tmp_path), "--json")
    assert code == 0
    rows = json.loads(out)["table3"]
    assert len(rows) == 10
    for r in rows:
        assert r["frequency_hz"] == pytest.approx(r["paper_matlab_hz"], rel=5e-4), r
    paper_head = next(f for lab, f, _ in _paper.TABLE3 if lab == "head")
    assert next(r for r in rows if r["label"] == "head")["paper_matlab_hz"] == paper_head
    assert (tmp_path / "table3.csv").read_text().startswith("label,frequency_hz")
    assert json.loads((tmp_path / "reproduce.json").read_text())["table3"] == rows


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["modes", "--set", "m_sprung=0"], "m_sprung must be > 0 kg"),
        (["modes", "--set", "c_seat=-1"], "c_seat must be >= 0"),
        (["modes", "--set", "k_tyre=nan"], "k_tyre must be > 0"),
        (["modes", "--set", "k_susp=1,2,3"], "k_susp takes 1 or 4"),
        (["modes", "--set", "m_seat=1,2,3,4"], "m_seat takes a single number"),
        (["modes", "--set", "wing=3"], "unknown vehicle field 'wing'"),
        (["modes", "--set", "k_seat"], "NAME=VALUE"),
        (["modes", "--set", "k_seat=soft"], "k_seat must be a number"),
        (["modes", "--vehicle", "/no/such/car.toml"], "cannot be read"),
    ],
)
def test_user_errors_exit_2_with_one_line(capsys, argv, needle):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_bad_vehicle_file_is_a_user_error(capsys, tmp_path):
    path = tmp_path / "car.toml"
    path.write_text("[vehicle\n")
    code, _, err = run_cli(capsys, "modes", "--vehicle", str(path))
    assert code == 2 and "does not parse" in err


def test_console_script_entry_point_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "ride_jax", "modes", "--set", "k_head=-1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    expected = "ride-jax modes: error: k_head must be > 0 N/m and finite, got -1.0"
    assert proc.stderr.strip() == expected
