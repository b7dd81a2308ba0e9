"""Robustness of the command line and the library (issue 12): each case is the command, its exit
status, its one stderr line and what is left on disk.

Most commands run in-process (``main``); the interrupt tests and the warm-cache test start real
``ride-jax`` processes, since signals and jaxlib's log level are per process.
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np
import pytest
import scipy.linalg
from commands import command_env, ride_jax, signal_mid_run

from ride_jax import assemble, paper_vehicle
from ride_jax._app.cli import EXIT_INFEASIBLE, EXIT_INTERRUPTED, TRACKS, _print_json, main
from ride_jax._model.assembly import design_check
from ride_jax._response.simulate import discretise

REPO = Path(__file__).resolve().parents[1]


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str, command: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"ride-jax {command}: error: "), err
    return lines[0]


def listing(folder: Path) -> list[str]:
    """Every entry under ``folder``, hidden temporary files included."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --- item 2: stiff legal designs ---------------------------------------------------------------

STIFF = [
    {"m_seat": 1e-6},
    {"m_head": 1e-6},
    {"m_unsprung": 1e-4},
    {"I_roll": 1e-6},
    {"c_tyre": 1e8},
    {"k_tyre": 1e12},
]


def _foh_reference(A, B_u, B_v, dt):
    """First-order-hold discretisation from scipy's expm (Van Loan's block matrix), written
    from x' = A x + B_u u + B_v u' with u linear over the step."""
    n, m = A.shape[0], B_u.shape[1]
    Z = np.zeros((n + 2 * m, n + 2 * m))
    Z[:n, :n] = A * dt
    Z[:n, n : n + m] = B_u * dt
    Z[:n, n + m :] = B_v
    Z[n : n + m, n + m :] = np.eye(m)
    E = scipy.linalg.expm(Z)
    Phi = E[:n, :n]
    Gamma0 = E[:n, n : n + m]  # response to a held input
    Gamma1 = E[:n, n + m :]  # response to the ramp u_k + sigma du
    return Phi, Gamma0 - Gamma1, Gamma1


@pytest.mark.parametrize("change", [{}, *STIFF], ids=lambda c: next(iter(c), "paper"))
def test_discretise_stiff_design_matches_scipy(change):
    vehicle = paper_vehicle().replace(**change)
    ss = assemble(vehicle).state_space
    A, B = np.asarray(ss.A), np.asarray(ss.B)
    dt = 1e-3
    d = discretise(vehicle, dt)
    Phi, G0, G1 = _foh_reference(A, B[:, :4], B[:, 4:], dt)
    for got, want in ((d.Phi, Phi), (d.G0, G0), (d.G1, G1)):
        got = np.asarray(got)
        assert np.all(np.isfinite(got))
        # Both agree with a long-double Taylor reference to ~1e-10 of the largest entry for these
        # ||Z||_1 ~ 1e7 cases (JAX's expm without balancing was 2e-6 off for k_tyre = 1e12).
        tol = 1e-12 if not change else 1e-9
        np.testing.assert_allclose(got, want, rtol=0, atol=tol * np.max(np.abs(want)))


def test_simulate_stiff_design_is_finite_and_matches_lsim(tmp_path, capsys):
    out = tmp_path / "r.csv"
    code, stdout, err = run_cli(
        capsys, "simulate", "--set", "m_seat=1e-6", "--duration", "0.5", "--out", out
    )
    assert code == 0, err
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.all(np.isfinite(table))
    # Independent check: scipy's lsim (its own first-order hold) on the same state space from
    # the same static start, for the sine road's wheel inputs read from the file.
    import scipy.signal

    vehicle = paper_vehicle().replace(m_seat=1e-6)
    ss = assemble(vehicle).state_space
    A, B, C = (np.asarray(x) for x in (ss.A, ss.B, ss.C))
    t, u = table[:, 0], table[:, -4:]
    du = np.gradient(u, t, axis=0)
    mats = assemble(vehicle).matrices
    q0 = np.linalg.solve(np.asarray(mats.K), np.asarray(mats.K_road) @ u[0])
    x0 = np.concatenate([q0, np.zeros(10)])
    # u' enters through B_v; lsim holds the derivative linear too, close enough at dt = 1 ms for
    # the seat acceleration to 1e-3 of its peak.
    _, _, x = scipy.signal.lsim((A, B, np.eye(20), np.zeros((20, 8))), np.hstack([u, du]), t, X0=x0)
    header = out.read_text().splitlines()[0].split(",")
    from ride_jax._model.assembly import CHANNELS

    row = CHANNELS.index("bounce")
    bounce_ref = x @ C[row]
    bounce = table[:, header.index("bounce")]
    np.testing.assert_allclose(bounce, bounce_ref, atol=2e-3 * np.max(np.abs(bounce_ref)))


def test_simulate_hopeless_design_is_an_error_with_no_file(tmp_path, capsys):
    # 1e-300 kg: no time step can resolve it; refused in one line, nothing on disk.
    out = tmp_path / "r.csv"
    code, _, err = run_cli(
        capsys, "simulate", "--set", "m_seat=1e-300", "--duration", "0.1", "--out", out
    )
    assert code == 2
    assert "natural frequency" in one_error_line(err, "simulate")
    assert listing(tmp_path) == []


def test_non_finite_history_is_refused_naming_channel_and_time():
    from ride_jax._app.cli import _check_finite_columns

    t = np.arange(5) * 0.01
    seat = np.array([0.0, 1.0, np.nan, np.nan, np.nan])
    with pytest.raises(ValueError, match=r"seat_acc is not finite from sample 2 on \(t = 0.02 s\)"):
        _check_finite_columns({"t": t, "seat_acc": seat}, "simulate")


# --- item 4: strict JSON -----------------------------------------------------------------------


def _strict_loads(text):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_print_json_is_strict_and_names_the_nulls(capsys):
    _print_json({"aw": float("nan"), "loads": [1.0, float("inf")], "n": np.float64(2.0)})
    out, err = capsys.readouterr()
    assert _strict_loads(out) == {"aw": None, "loads": [1.0, None], "n": 2.0}
    assert err.strip() == "ride-jax: warning: non-finite values written as null: aw, loads[1]"


def test_comfort_json_of_impossible_design_is_an_error_not_nan(capsys):
    code, out, err = run_cli(capsys, "comfort", "--set", "k_tyre=1e-30", "--json")
    assert code == 2 and out == ""
    assert "static tyre loads" in one_error_line(err, "comfort")


# --- item 5: requests too large --------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "--duration", "1e6"], ["GB", "limit", "--duration"]),
        (["simulate", "--duration", "inf"], ["--duration", "finite", "inf"]),
        (["simulate", "--road", "iso8608:C:" + "9" * 25], ["seed", "2^63", "9" * 25]),
        (["sweep", "--n", "1000000000", "--vary", "k_susp=1e4:3e4"], ["--n", "GB", "limit"]),
        (["sweep", "--n", "4", "--vary", "k_susp=1e4:3e4", "--seed", "-1"], ["--seed", "-1"]),
    ],
)
def test_too_large_or_out_of_range_is_one_line_before_any_work(tmp_path, capsys, argv, words):
    out = tmp_path / "r.csv"
    start = time.perf_counter()
    code, _, err = run_cli(capsys, *argv, "--out", out)
    assert code == 2
    line = one_error_line(err, argv[0])
    assert all(w in line for w in words), line
    assert listing(tmp_path) == []
    assert time.perf_counter() - start < 60  # refused up front, not after trying


# --- item 6: vehicle files ---------------------------------------------------------------------


def test_vehicle_key_outside_the_table_is_refused(tmp_path, capsys):
    f = tmp_path / "car.toml"
    f.write_text("k_seat = 5e4\n[vehicle]\nm_seat = 8.0\n")
    code, _, err = run_cli(capsys, "modes", "--vehicle", f)
    assert code == 2
    line = one_error_line(err, "modes")
    assert "k_seat outside the [vehicle] table" in line


def test_vehicle_suffix_checked_before_reading(capsys):
    start = time.perf_counter()
    code, _, err = run_cli(capsys, "modes", "--vehicle", "/dev/zero")
    assert code == 2
    assert "must end in .toml or .json" in one_error_line(err, "modes")
    assert time.perf_counter() - start < 30


def test_vehicle_file_size_is_bounded(tmp_path, capsys, monkeypatch):
    from ride_jax import _io

    monkeypatch.setattr(_io, "MAX_INPUT_BYTES", 1024)
    f = tmp_path / "big.toml"
    f.write_text("# " + "x" * 2000 + "\n")
    code, _, err = run_cli(capsys, "modes", "--vehicle", f)
    assert code == 2
    assert "larger than the" in one_error_line(err, "modes")


def test_binary_toml_names_the_file_and_what_is_expected(tmp_path, capsys):
    f = tmp_path / "car.toml"
    f.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff")
    code, _, err = run_cli(capsys, "modes", "--vehicle", f)
    assert code == 2
    line = one_error_line(err, "modes")
    assert str(f) in line and "not UTF-8 text" in line and ".toml" in line


def test_empty_vehicle_file_notes_the_paper_car(tmp_path, capsys):
    f = tmp_path / "car.toml"
    f.write_text("# nothing yet\n")
    code, out, err = run_cli(capsys, "modes", "--vehicle", f, "--json")
    assert code == 0
    assert len(_strict_loads(out)["modes"]) == 10
    assert err.strip() == (
        f"ride-jax: warning: vehicle file {str(f)!r} holds no fields: using the paper's vehicle"
    )


# --- item 7: physically impossible designs -----------------------------------------------------


@pytest.mark.parametrize(
    ("setting", "words"),
    [
        ("x_seat=30", "static tyre loads"),
        ("m_sprung=1e-30", "natural frequency"),
        ("k_susp=1e-30", "static tyre loads"),
    ],
)
def test_impossible_design_is_one_line(capsys, setting, words):
    code, out, err = run_cli(capsys, "modes", "--set", setting)
    assert code == 2 and out == ""
    assert words in one_error_line(err, "modes")


def test_design_check_traced_and_in_the_problem():
    from ride_jax._model.assembly import DOF_NAMES, GRAVITY

    base = paper_vehicle()
    batch = jax.tree.map(
        lambda a, b: jax.numpy.stack([a, b]), base, base.replace(x_seat=30.0, k_susp=1e-30)
    )
    check = jax.jit(jax.vmap(design_check))(batch)
    assert np.asarray(check.ok).tolist() == [True, False]
    # Vertical balance of the paper's car: the tyre loads carry every translating mass.
    M = np.diag(np.asarray(assemble(base).matrices.M))
    vertical = [i for i, name in enumerate(DOF_NAMES) if name not in ("pitch", "roll")]
    assert np.sum(np.asarray(check.tyre_load[0])) == pytest.approx(
        GRAVITY * M[vertical].sum(), rel=1e-9
    )
    assert float(check.min_frequency_hz[0]) == pytest.approx(0.7354, rel=2e-3)  # roll mode
    from ride_jax import standard_problem

    problem = standard_problem()
    g = jax.jit(problem.constraint_values)(base.replace(x_seat=30.0))
    assert np.all(np.isnan(np.asarray(g)))


# --- item 8: messages and validation before output ---------------------------------------------


def test_out_under_proc_is_refused_without_temp_names(capsys):
    code, _, err = run_cli(capsys, "simulate", "--out", "/proc/r.csv")
    assert code == 2
    line = one_error_line(err, "simulate")
    assert "/proc" in line and "not writable" in line and "/.r.csv" not in line


def test_out_onto_a_folder_is_refused(tmp_path, capsys):
    (tmp_path / "r.csv").mkdir()
    code, _, err = run_cli(capsys, "simulate", "--out", tmp_path / "r.csv")
    assert code == 2
    assert "is a folder" in one_error_line(err, "simulate")
    assert listing(tmp_path) == ["r.csv"]


def test_simulate_plot_unwritable_figure_leaves_nothing(tmp_path, capsys):
    (tmp_path / "r.png").mkdir()  # the figure path cannot be a file
    code, _, err = run_cli(capsys, "simulate", "--plot", "--out", tmp_path / "r.csv")
    assert code == 2
    assert "--plot figure" in one_error_line(err, "simulate")
    assert listing(tmp_path) == ["r.png"]


def test_optimise_starts_zero_leaves_no_folder(tmp_path, capsys):
    code, _, err = run_cli(capsys, "optimise", "--starts", "0", "--out", tmp_path / "opt")
    assert code == 2
    assert "--starts must be >= 1, got 0" in one_error_line(err, "optimise")
    assert listing(tmp_path) == []


def test_ragged_profile_is_one_line(tmp_path, capsys):
    f = tmp_path / "p.csv"
    f.write_text("0,0.0,0.0\n0.1,0.001\n0.2,0.0,0.002\n")
    code, _, err = run_cli(capsys, "road", "--profile", f)
    assert code == 2
    assert str(f) in one_error_line(err, "road")


# --- item 9: small things ----------------------------------------------------------------------


def test_help_documents_exit_statuses(capsys):
    with pytest.raises(SystemExit):
        main(["optimise", "--help"])
    out, _ = capsys.readouterr()
    assert f"{EXIT_INFEASIBLE} no start met every constraint" in " ".join(out.split())
    assert EXIT_INTERRUPTED == 130


def test_cli_track_names_match_the_library():
    from ride_jax._road.roads import TRACKS as LIBRARY_TRACKS

    assert TRACKS == LIBRARY_TRACKS


def test_save_problem_writes_exact_values_without_x64(tmp_path):
    f = tmp_path / "p.toml"
    code = (
        "import ride_jax as rj; v = rj.paper_vehicle().replace(m_seat=7.7, x_seat=0.1); "
        f"rj.save_problem(rj.standard_problem().replace(vehicle=v), {str(f)!r})"
    )
    subprocess.run([sys.executable, "-c", code], env=command_env(), check=True, timeout=300)
    text = f.read_text()
    assert "m_seat = 7.7" in text and "x_seat = 0.1" in text
    assert "7.699999" not in text and "0.10000000149" not in text


# --- cache log and interrupts: real processes ----------------------------------------------------


def test_warm_cache_command_has_clean_stderr(tmp_path):
    # Started as from a process that has imported jax, which sets TF_CPP_MIN_LOG_LEVEL=1.
    env = command_env(RIDE_JAX_CACHE_DIR=str(tmp_path / "cache"), TF_CPP_MIN_LOG_LEVEL="1")
    argv = ride_jax("comfort")  # modes compiles nothing (numpy for one design)
    first = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert any((tmp_path / "cache").iterdir())  # the cache was filled
    second = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0
    # No "Target machine feature" lines on a cache hit; the paper's car on class C is in
    # tension now and then, and that warning is stderr's (issue 39: warnings on stderr).
    lines = second.stderr.splitlines()
    assert [ln for ln in lines if not ln.startswith("ride-jax comfort: warning: ")] == []


def _check_interrupted(code, err, command, folder):
    assert code == EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    assert err.splitlines()[-1] == f"ride-jax {command}: interrupted"
    assert listing(folder) == []


def test_interrupt_during_compilation_and_during_work(tmp_path):
    # optimise: SIGINT 4 s in, while jax compiles the first solve (no cache).
    a = tmp_path / "a"
    a.mkdir()
    code, err = signal_mid_run(["optimise", "--starts", "2", "--out", "opt"], a, after_s=4.0)
    _check_interrupted(code, err, "optimise", a)
    # sweep: SIGINT once the progress bar runs (the work), time-domain metrics so it lasts.
    b = tmp_path / "b"
    b.mkdir()
    argv = ["sweep", "--n", "64", "--chunk", "8", "--vary", "k_susp=1e4:3e4", "--plot"]
    argv += ["--road", "sine", "--metrics", "seat_acc_rms", "--duration", "60", "--out", "s.csv"]
    code, err = signal_mid_run(argv, b, after_text="evaluate:")
    _check_interrupted(code, err, "sweep", b)
    # comfort: SIGINT at 2 s, during imports and the first compilation.
    c = tmp_path / "c"
    c.mkdir()
    code, err = signal_mid_run(["comfort", "--method", "time", "--json"], c, after_s=2.0)
    _check_interrupted(code, err, "comfort", c)


def test_plot_with_non_finite_data_says_so_in_one_line(tmp_path):
    """Issue 12 item 8: NaN data give one clear error, not matplotlib's axis-limit traceback."""
    import math

    import ride_jax as rj

    with pytest.raises(
        ValueError, match=r"cannot plot the comfort bands: its values are not finite"
    ):
        rj.plot_comfort({"design": math.nan}, path=tmp_path / "c.png")
    assert not (tmp_path / "c.png").exists()
    # A finite value still plots (the guard does not get in the way).
    assert rj.plot_comfort({"design": 0.7}, path=tmp_path / "ok.png").stat().st_size > 1000
