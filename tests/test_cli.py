"""Command line: output formats and user errors (exit status 2, one line, no traceback)."""

import json
import subprocess
import sys

import pytest

from ride_jax._app import paper as _paper
from ride_jax._app.cli import main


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
    data = json.loads(out)
    rows = data["table3"]
    assert len(rows) == 10
    # Both road inputs of the paper's test, the same keys (issue 13 section 6).
    assert set(data["steady_state_in_phase"]) == set(data["steady_state"])
    assert data["steady_state_in_phase"]["pitch_pp_deg"] == pytest.approx(0.032, abs=1e-3)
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


# -- sweep --problem, optimise --vary/--road/--method adam ---------------------------------------


def test_sweep_problem_file_sets_the_feasibility(tmp_path, capsys):
    import numpy as np

    import ride_jax as rj

    strict = rj.standard_problem().replace(max_susp_defl_rms=0.001)  # 1 mm: nothing passes
    path = tmp_path / "strict.toml"
    rj.save_problem(strict, path)
    out = tmp_path / "s.csv"
    argv = ["sweep", "--vary", "k_susp_front=10000:60000:log", "--n", "4", "--quiet", "--json"]
    code, text, _ = run_cli(capsys, *argv, "--metrics", "comfort,feasible", "--out", str(out))
    assert code == 0
    loose = rj.read_table(out)
    code, text, _ = run_cli(
        capsys, *argv, "--metrics", "comfort,feasible", "--problem", str(path), "--out", str(out)
    )
    assert code == 0 and json.loads(text)["feasible"] == 0
    table = rj.read_table(out)
    assert np.all(table["valid"] == 1) and np.all(table["feasible"] == 0)
    # The strict problem's own constraint at each design: the largest normalised constraint.
    designs = rj.sample(["k_susp_front=10000:60000:log"], 4, seed=0)
    for i in range(4):
        v = rj.Vehicle(**{n: getattr(designs, n)[i] for n in rj.FIELD_NAMES})
        g = np.asarray(strict.constraint_values(v))
        assert table["constraint_max"][i] == pytest.approx(g.max(), rel=1e-9)
    assert loose["comfort"] == pytest.approx(table["comfort"], rel=1e-12)


def test_optimise_vary_road_and_adam(tmp_path, capsys):
    import numpy as np

    import ride_jax as rj

    out = tmp_path / "o"
    code, text, err = run_cli(
        capsys,
        "optimise",
        "--vary",
        "c_seat=50:2000",
        "--road",
        "iso8608:D",
        "--speed-kmh",
        "60",
        "--method",
        "adam",
        "--starts",
        "1",
        "--out",
        str(out),
        "--json",
        "--quiet",
    )
    data = json.loads(text)
    # Exit status 3 says "no feasible design": on class D at 60 km/h the paper car's r.m.s.
    # suspension deflection is about three times its 20 mm limit, and the seat damper, the only
    # variable, moves it by a few per cent.
    assert code == 3 and data["status"] == "infeasible", err
    assert list(data["design"]) == ["c_seat"] and data["method"] == "adam"
    # The objective is J of the optimised vehicle on class D at 60 km/h, computed here.
    v = rj.paper_vehicle().replace(c_seat=data["design"]["c_seat"])
    m = rj.ride_metrics(v, rj.iso8608_road("D"), speed=60 / 3.6)
    j = float(np.sqrt((m.seat_aw**2 + m.head_aw**2) / 2))
    assert data["objective"] == pytest.approx(j, rel=1e-9)
