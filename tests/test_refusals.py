"""Right or refused at the command line (issue 39 items 3, 5, 6, 7).

Each case runs the real command in a process of its own (its exit status, its one stderr line,
what it left on disk); the refusals must come before any work, so they are fast. The commands
run a few at a time from one module fixture, so the file costs little more than its slowest
command. The Python entry points raise ValueError naming the argument and the limit.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from commands import command_env, ride_jax, signal_mid_run

import ride_jax as rj
from ride_jax import _io

TIMEOUT_S = 120  # a hang (a FIFO read) fails the case instead of the suite


def listing(folder: Path) -> list[str]:
    """Every entry under ``folder``, hidden temporary files included."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --- the inputs --------------------------------------------------------------------------------


def _profile(folder: Path, name: str, length: float, dx: float, z=None) -> str:
    x = np.linspace(0.0, length, round(length / dx) + 1)  # ends at ``length`` exactly
    rng = np.random.default_rng(1)
    heights = np.cumsum(rng.normal(size=x.size)) * 1e-4 if z is None else z(x)
    np.savetxt(folder / name, np.c_[x, heights], delimiter=",", header="x,z", comments="")
    return name


def _inputs(folder: Path) -> None:
    _profile(folder, "rough.csv", 500.0, 0.05)
    _profile(folder, "fifty.csv", 50.0, 0.1)  # the 50 m profile
    _profile(folder, "twenty.csv", 20.0, 0.05)
    _profile(folder, "flat.csv", 500.0, 0.05, z=np.zeros_like)
    (folder / "dup.json").write_text('{"m_sprung": 1000.0, "m_sprung": 1200.0}')
    (folder / "bom.toml").write_bytes(b"\xef\xbb\xbfm_sprung = 1234.0\n")
    os.mkfifo(folder / "fifo.toml")
    os.mkfifo(folder / "fifo.csv")
    for name in ("huge.csv", "huge.crg"):  # sparse: over the 256 MiB cap, no disk used
        with open(folder / name, "wb") as fh:
            fh.truncate(_io.MAX_DATA_BYTES + 1024**2)


INPUTS = (
    "bom.toml",
    "dup.json",
    "fifo.csv",
    "fifo.toml",
    "fifty.csv",
    "flat.csv",
    "huge.crg",
    "huge.csv",
    "rough.csv",
    "twenty.csv",
)


class Case(NamedTuple):
    argv: tuple[str, ...]
    status: int
    line: str  # a part of the one stderr line ("" for none: a success prints nothing there)
    left: tuple[str, ...] = ()  # what the command leaves beside the inputs
    process: bool = True  # False: a variant of a case above, run by main() in this process


REFUSED = 2
VARY = ("--vary", "k_susp=1e4:3e4")
PREFIX = "ride-jax {}: error: "

# Every refusal of the issue: the command, its exit status, its stderr line, what it leaves.
CASES: dict[str, Case] = {
    # item 3: work and memory bounded up front
    "road_dx_1e-9": Case(
        ("road", "--profile", "rough.csv", "--dx", "1e-9"),
        REFUSED,
        "--dx 1e-09 m is too fine for the 500 m profile: 5e+11 samples, over the 16777216 "
        "allowed; use --dx >= 2.99e-05 m",
    ),
    "road_dx_1e-6": Case(
        ("road", "--profile", "rough.csv", "--dx", "1e-6"),
        REFUSED,
        "--dx 1e-06 m is too fine for the 500 m profile: 5e+08 samples",
        process=False,
    ),
    "optimise_starts": Case(
        ("optimise", "--starts", "1000000000"),
        REFUSED,
        "--starts must be <= 4096 (each start is a whole optimisation run), got 1000000000",
    ),
    "sweep_history": Case(
        ("sweep", "--n", "100000", "--duration", "1e5", "--road", "bump:0.05:1", *VARY),
        REFUSED,
        "--duration / --dt = 5e+07 time steps would store 25.6 GB, over the 2.15 GB limit",
    ),
    "sweep_design_steps": Case(
        ("sweep", "--n", "100000", "--duration", "1000", "--road", "bump:0.05:1", *VARY),
        REFUSED,
        "--n 100000 designs x --duration / --dt = 5e+05 time steps is 5e+10 design-steps, over "
        "the 1e+10 limit",
        process=False,
    ),
    "sweep_time_metric_on_iso_road": Case(
        ("sweep", "--n", "100000", "--duration", "1e5", "--metrics", "seat_acc_rms", *VARY),
        REFUSED,
        "--duration / --dt = 5e+07 time steps would store 25.6 GB",
        process=False,
    ),
    "profile_size": Case(
        ("road", "--profile", "huge.csv"),
        REFUSED,
        "profile 'huge.csv' is 257.0 MiB, larger than the 256 MiB allowed",
    ),
    "crg_size": Case(
        ("simulate", "--road", "crg:huge.crg", "--duration", "1"),
        REFUSED,
        "crg file 'huge.crg' is 257.0 MiB, larger than the 256 MiB allowed",
    ),
    # item 5: paths
    "simulate_one_png_twice": Case(
        ("simulate", "--out", "c.csv", "--plot", "--damper-plot", "./c.png"),
        REFUSED,
        "--plot (FILE.png beside --out) and --damper-plot both write './c.png'",
    ),
    "comfort_one_png_twice": Case(
        ("comfort", "--plot", "same.png", "--seat-card", "same.png"),
        REFUSED,
        "--plot and --seat-card both write 'same.png'; give them different files",
        process=False,
    ),
    # item 6: measured profiles at the edges
    "road_dx_100": Case(
        ("road", "--profile", "rough.csv", "--dx", "100"),
        REFUSED,
        "--dx 100 m is too coarse for the 500 m profile (6 samples): the ISO 8608 class "
        "estimate needs two octave bands of its PSD; use --dx <= 0.869 m",
    ),
    "road_50_m": Case(
        ("road", "--profile", "fifty.csv"),
        REFUSED,
        "--dx 0.1 m is too coarse for the 50 m profile (501 samples)",
    ),
    "road_20_m": Case(
        ("road", "--profile", "twenty.csv"),
        REFUSED,
        "the profile is 20 m long, too short for the ISO 8608 class estimate: two octave bands "
        "of its PSD need about 31.2 m",
        process=False,
    ),
    "road_flat": Case(("road", "--profile", "flat.csv", "--iri", "--json"), 0, ""),
    # item 7: the smaller list
    "fifo_vehicle": Case(
        ("modes", "--vehicle", "fifo.toml"),
        REFUSED,
        "vehicle file 'fifo.toml' is a FIFO (named pipe); give a file",
    ),
    "fifo_profile": Case(
        ("road", "--profile", "fifo.csv"),
        REFUSED,
        "profile 'fifo.csv' is a FIFO (named pipe); give a file",
    ),
    "json_duplicate_key": Case(
        ("modes", "--vehicle", "dup.json"),
        REFUSED,
        "vehicle file 'dup.json' does not parse: key 'm_sprung' is given twice",
    ),
    "sweep_seed": Case(
        ("sweep", "--road", "iso8608:C:-3", "--n", "2", "--vary", "k_susp=1e4:3e4"),
        REFUSED,
        "--road 'iso8608:C:-3': the seed must be an integer in [0, 2^63 - 1], got -3",
    ),
    "bom_toml": Case(("modes", "--json", "--vehicle", "bom.toml"), 0, ""),
    "set_front": Case(("modes", "--json", "--set", "k_susp_front=20000"), 0, ""),
    "set_front_two_values": Case(
        ("modes", "--set", "k_susp_front=1,2"),
        REFUSED,
        "--set k_susp_front takes one number, got '1,2'",
        process=False,
    ),
    "speed_simulate": Case(
        ("simulate", "--speed-kmh", "1e300"),
        REFUSED,
        "--speed-kmh must be > 0 and <= 1000 km/h, got 1e+300",
    ),
    "speed_comfort": Case(
        ("comfort", "--speed-kmh", "1e300"),
        REFUSED,
        "--speed-kmh must be > 0 and <= 1000 km/h",
        process=False,
    ),
    "speed_sweep": Case(
        ("sweep", "--speed-kmh", "1e300", "--n", "2", "--vary", "k_susp=1e4:3e4"),
        REFUSED,
        "--speed-kmh must be > 0 and <= 1000 km/h",
        process=False,
    ),
    "speed_optimise": Case(
        ("optimise", "--speed-kmh", "1e300"),
        REFUSED,
        "--speed-kmh must be > 0 and <= 1000 km/h",
        process=False,
    ),
    "t_start_negative": Case(
        ("comfort", "--method", "time", "--t-start", "-1"),
        REFUSED,
        "--t-start must be >= 0 s and finite, got -1.0",
        process=False,
    ),
    # the nonlinear (semi-active) run with a tyre that pulls: the warning names the tyre
    "semi_active_lift_off": Case(
        ("simulate", "--road", "iso8608:F:1", "--speed-kmh", "100", "--duration", "1")
        + ("--set", "semi_active=skyhook", "--set", "c_sky=2000", "--set", "c_min=300")
        + ("--set", "c_max=4000", "--out", "sa.csv"),
        0,
        "ride-jax simulate: warning: the tyre is in tension ",
        ("sa.csv",),
    ),
    # a lift-off warning (class F at 100 km/h): on stderr in text mode, as with --json
    "warning_on_stderr": Case(
        ("comfort", "--road", "iso8608:F", "--speed-kmh", "100"),
        0,
        "ride-jax comfort: warning: the linear tyre is in tension with probability",
    ),
}


class Run(NamedTuple):
    status: int
    stdout: str
    stderr: str
    left: list[str]
    seconds: float


def _run(case_id: str, case: Case, root: Path) -> Run:
    folder = root / case_id
    folder.mkdir()
    _inputs(folder)
    argv = list(case.argv)
    start = time.perf_counter()
    proc = subprocess.run(
        ride_jax(*argv),
        cwd=folder,
        env=command_env(),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        stdin=subprocess.DEVNULL,
    )
    seconds = time.perf_counter() - start
    left = [p for p in listing(folder) if p not in INPUTS]
    return Run(proc.returncode, proc.stdout, proc.stderr, left, seconds)


def _run_here(case: Case, folder: Path, monkeypatch, capsys) -> Run:
    """``case`` by ``ride_jax._app.cli.main`` in this process (jax is imported already)."""
    from ride_jax._app.cli import main

    _inputs(folder)
    monkeypatch.chdir(folder)
    start = time.perf_counter()
    status = main(list(case.argv))
    seconds = time.perf_counter() - start
    out, err = capsys.readouterr()
    return Run(status, out, err, [p for p in listing(folder) if p not in INPUTS], seconds)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Run]:
    root = tmp_path_factory.mktemp("refusals")
    with ThreadPoolExecutor(max_workers=4) as pool:
        futures = {k: pool.submit(_run, k, c, root) for k, c in CASES.items() if c.process}
        return {k: f.result() for k, f in futures.items()}


@pytest.mark.parametrize("case_id", [k for k, c in CASES.items() if c.status == REFUSED])
def test_refused_in_one_line_before_any_work(runs, case_id, tmp_path, monkeypatch, capsys):
    case = CASES[case_id]
    run = runs[case_id] if case.process else _run_here(case, tmp_path, monkeypatch, capsys)
    command = case.argv[0]
    assert run.status == REFUSED, run.stderr
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, run.stderr  # one line, no traceback
    assert lines[0].startswith(PREFIX.format(command)), run.stderr
    assert case.line in lines[0], lines[0]
    assert "np.float64" not in lines[0] and "segment_length" not in lines[0]
    assert run.stdout == ""
    assert run.left == list(case.left)  # nothing written, no hidden partial file
    assert run.seconds < TIMEOUT_S


def test_flat_profile_is_class_a_with_iri_zero(runs):
    run = runs["road_flat"]
    assert run.status == 0 and run.stderr == "", run.stderr
    out = json.loads(run.stdout)
    assert out["class"] == ["A", "A"]
    assert out["gd_n0"] == [0.0, 0.0] and out["gd_n0_w2"] == [0.0, 0.0]
    assert out["waviness"] == [None, None]  # any waviness fits a zero PSD
    assert out["iri_m_per_km"] == [0.0, 0.0]  # a flat road moves the golden car not at all


def _modes(capsys, *argv: str) -> dict:
    from ride_jax._app.cli import main

    capsys.readouterr()
    assert main(["modes", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_bom_toml_reads_as_without_the_mark(runs, capsys):
    run = runs["bom_toml"]
    assert run.status == 0 and run.stderr == "", run.stderr
    assert json.loads(run.stdout) == _modes(capsys, "--set", "m_sprung=1234")
    assert json.loads(run.stdout) != _modes(capsys)  # m_sprung = 1234 was read


def test_set_takes_the_corner_spellings_vary_takes(runs, capsys):
    run = runs["set_front"]
    assert run.status == 0 and run.stderr == "", run.stderr
    rear = [float(k) for k in np.asarray(rj.paper_vehicle().k_susp)[2:]]
    per_corner = f"k_susp=20000,20000,{rear[0]!r},{rear[1]!r}"  # the same design spelt out
    assert json.loads(run.stdout) == _modes(capsys, "--set", per_corner)
    assert json.loads(run.stdout) != _modes(capsys)


def test_warnings_go_to_stderr_in_text_mode(runs):
    run = runs["warning_on_stderr"]
    assert run.status == 0, run.stderr
    assert "warning" not in run.stdout
    assert CASES["warning_on_stderr"].line in run.stderr
    assert run.stdout.startswith("Comfort on iso8608:F")


# --- item 5: signals ----------------------------------------------------------------------------


def test_sigterm_exits_143_and_leaves_nothing(tmp_path):
    """SIGTERM (timeout, docker, CI) during ``simulate --out s.npz --plot``: exit 143, no file,
    no hidden partial ``.s.npz.*`` file."""
    argv = ["simulate", "--out", "s.npz", "--plot", "--duration", "600", "--road", "iso8608:C"]
    # "[simulate] 600001 time steps ...": the work begins; SIGTERM 1 s into it.
    code, text = signal_mid_run(
        argv, tmp_path, sig=signal.SIGTERM, after_text="time steps", after_s=1.0, timeout=TIMEOUT_S
    )
    assert code == 143, text
    assert "Traceback" not in text
    assert text.splitlines()[-1] == "ride-jax simulate: terminated"
    assert listing(tmp_path) == []


_SIGNAL_SCRIPT = """
import os, signal, sys, time
from ride_jax import _io
from ride_jax._app import cli
signal.signal(signal.SIGTERM, cli._interrupted)
with _io.output_transaction():
    _io.write_text_atomic("a.txt", "a")
    if sys.argv[1] == "during":
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)
os.kill(os.getpid(), signal.SIGTERM)  # after the commit
time.sleep(30)
"""


@pytest.mark.parametrize(("when", "status", "left"), [("during", 143, []), ("after", 0, ["a.txt"])])
def test_a_signal_after_the_commit_exits_0(tmp_path, when, status, left):
    proc = subprocess.run(
        [sys.executable, "-c", _SIGNAL_SCRIPT, when],
        cwd=tmp_path,
        env=command_env(),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert proc.returncode == status, proc.stderr
    assert listing(tmp_path) == left


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_output_folder_honours_the_umask(tmp_path, umask):
    """``optimise --out`` stages its folder with mkdtemp (0700); committed, it has the mode a
    plain ``mkdir`` gives (0777 less the umask), as its files have 0666 less the umask."""
    previous = os.umask(umask)
    try:
        with _io.output_transaction():
            staged = _io.staged_dir(tmp_path / "out")
            _io.write_text_atomic(staged / "result.json", "{}")
        os.mkdir(tmp_path / "plain")
    finally:
        os.umask(previous)
    mode = (tmp_path / "out").stat().st_mode & 0o777
    assert mode == 0o777 & ~umask == (tmp_path / "plain").stat().st_mode & 0o777
    assert (tmp_path / "out" / "result.json").stat().st_mode & 0o777 == 0o666 & ~umask


# --- the Python entry points ----------------------------------------------------------------------


def test_optimise_starts_bounded_before_allocating():
    from ride_jax._design.optimise import MAX_STARTS

    with pytest.raises(ValueError, match=rf"starts must be <= {MAX_STARTS} .*got 1000000000"):
        rj.optimise(rj.standard_problem(), starts=10**9)


def test_sample_bounded_before_allocating():
    with pytest.raises(ValueError, match=r"n = 1000000000000 designs of 1 varied field would take"):
        rj.sample(["k_susp=1e4:3e4"], 10**12)


def test_load_profile_refuses_a_fifo_and_a_huge_file(tmp_path):
    os.mkfifo(tmp_path / "p.csv")
    with pytest.raises(ValueError, match=r"is a FIFO \(named pipe\)"):
        rj.load_profile(str(tmp_path / "p.csv"))
    with open(tmp_path / "big.npz", "wb") as fh:
        fh.truncate(_io.MAX_DATA_BYTES + 1)
    with pytest.raises(ValueError, match=r"larger than the 256 MiB allowed"):
        rj.load_profile(str(tmp_path / "big.npz"))


def test_road_class_of_a_flat_track_and_short_profiles():
    from ride_jax._road.profile import check_profile_sampling, road_class

    x = np.arange(0.0, 500.0, 0.05)
    z = np.c_[np.zeros_like(x), 1e-3 * np.random.default_rng(0).normal(size=x.size)]
    fit = road_class(x, z)
    assert fit["class"][0] == "A" and fit["gd_n0"][0] == 0.0 and np.isnan(fit["waviness"][0])
    assert fit["gd_n0"][1] > 0  # the rough track is fitted as before
    with pytest.raises(ValueError, match=r"^band must span at least one octave, got \(0.6, 1\) "):
        road_class(x, z, band=(0.6, 1.0))
    # The step the message offers works; 1 % coarser does not.
    with pytest.raises(ValueError, match=r"use dx <= 0.869 m") as err:
        check_profile_sampling(500.0, 100.0)
    best = float(str(err.value).rsplit("<= ", 1)[1].split()[0])
    check_profile_sampling(500.0, best)
    with pytest.raises(ValueError, match="too coarse"):
        check_profile_sampling(500.0, best * 1.05)


def test_lift_off_warning_names_the_tyre_in_a_nonlinear_run():
    from ride_jax._response.lift_off import lift_off_warning

    linear = lift_off_warning([0.0, 0.02, 0.0, 0.0])
    assert "this linear answer is optimistic" in linear
    nonlinear = lift_off_warning([0.0, 0.02, 0.0, 0.0], linear=False)
    assert "linear" not in nonlinear.replace("tyre_lift_off", "")
    assert nonlinear.startswith("warning: the tyre is in tension 2 % of the time at corner 2")
    assert nonlinear.endswith("set tyre_lift_off = true")


def test_semi_active_run_does_not_call_itself_linear(runs):
    run, case = runs["semi_active_lift_off"], CASES["semi_active_lift_off"]
    assert run.status == 0, run.stderr
    (line,) = [ln for ln in run.stderr.splitlines() if "warning" in ln]
    assert line.startswith(case.line) and "linear" not in line.replace("tyre_lift_off", "")
    assert run.left == list(case.left)


def test_text_report_says_inside_the_caution_zone(capsys):
    from ride_jax._app.cli import _print_seat_axes

    seat = dict(aw_x=0.1, aw_y=0.1, aw_z=0.5, total_value=0.55, total_value_band="a little")
    exposure = dict(
        exposure_h=8.0,
        a8=0.5,
        a8_axis="z",
        a8_verdict="below the action value",
        vdv=5.0,
        vdv_source="signal",
        vdv_verdict="below",
        caution_zone_b1=(0.43, 0.86),
        health_aw=0.5,
        health_b1="caution",
        health_b2="below",
        msdv=None,
        msdv_note="n/a",
    )
    _print_seat_axes(seat, {"exposure": exposure})
    out = capsys.readouterr().out
    assert "m/s^2 is inside the B.1 caution zone 0.43-0.86 m/s^2" in out
    assert "is caution the" not in out


def test_t_start_zero_is_accepted_as_documented():
    import argparse

    from ride_jax._app.cli import _check_comfort_time_args

    args = argparse.Namespace(duration=10.0, dt=0.002, t_start=0.0)
    _check_comfort_time_args(args, rj.paper_vehicle())  # ">= 0": 0 is allowed
    with pytest.raises(ValueError, match=r"--t-start must be >= 0 s and finite, got -0.5"):
        _check_comfort_time_args(argparse.Namespace(duration=10.0, dt=0.002, t_start=-0.5), None)
