"""``ride-jax comfort``: wiring, methods agreeing with each other, and user errors."""

import json

import numpy as np
import pytest

import ride_jax as rj
from ride_jax._app.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_frequency_method_json_matches_library(capsys):
    code, out, _ = run(capsys, "comfort", "--json", "--set", "c_susp=1500")
    assert code == 0
    data = json.loads(out)
    v = rj.paper_vehicle().replace(c_susp=1500.0)
    # The command line's default tracks: isotropic at the vehicle's track width.
    road = rj.iso8608_road("C", tracks="isotropic", track_width=float(rj.vehicle_track_width(v)))
    m = rj.ride_metrics(v, road, speed=80 / 3.6)
    assert data["tracks"] == "isotropic"
    assert data["seat"]["aw"] == pytest.approx(float(m.seat_aw), rel=1e-12)
    assert data["head"]["aw"] == pytest.approx(float(m.head_aw), rel=1e-12)
    assert data["seat"]["band"] == rj.comfort_band(float(m.seat_aw)).main
    np.testing.assert_allclose(data["suspension_deflection_rms_m"], m.susp_defl_rms, rtol=1e-12)
    # Tyre load ratio = dynamic r.m.s. / static load from gravity (independent statics).
    static = np.asarray(rj.static_equilibrium(v).tyre_load)
    np.testing.assert_allclose(
        data["tyre_load_ratio"], np.asarray(m.tyre_force_rms) / static, rtol=1e-12
    )


def test_time_method_agrees_with_frequency_method(capsys):
    """A 120 s random-road run against the exact stationary answer (within 10 %)."""
    _, out_f, _ = run(capsys, "comfort", "--json", "--set", "c_susp=1500")
    _, out_t, _ = run(
        capsys,
        "comfort",
        "--json",
        "--set",
        "c_susp=1500",
        "--method",
        "time",
        "--duration",
        "120",
        "--dt",
        "0.004",
    )
    freq, time = json.loads(out_f), json.loads(out_t)
    assert time["seat"]["aw"] == pytest.approx(freq["seat"]["aw"], rel=0.10)
    assert time["head"]["aw"] == pytest.approx(freq["head"]["aw"], rel=0.10)
    assert time["seat"]["vdv"] > 0 and time["seat"]["mtvv"] >= time["seat"]["aw"] * 0.9


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["comfort", "--road", "sine"], "--method time"),
        (["comfort", "--road", "iso8608:Q"], "unknown ISO 8608 road class"),
        (["comfort", "--speed-kmh", "-3"], "--speed-kmh must be > 0"),
        (["comfort", "--set", "c_seat=-1"], "c_seat must be >= 0"),
    ],
)
def test_user_errors(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1


def test_seat_floor_lift_off_keys(capsys, tmp_path):
    """Issue 13 keys against the library; the head gets no Annex C verdict (null)."""
    png = tmp_path / "seat.png"
    code, out, err = run(
        capsys, "comfort", "--json", "--road", "iso8608:D", "--travel", "0.06", "--plot", str(png)
    )
    assert code == 0
    data = json.loads(out)
    v = rj.paper_vehicle()
    road = rj.iso8608_road("D", tracks="isotropic", track_width=float(rj.vehicle_track_width(v)))
    sm = rj.seat_metrics(v, road, speed=80 / 3.6)
    m = rj.ride_metrics(v, road, speed=80 / 3.6)
    assert data["seat"]["resonance_hz"] == pytest.approx(float(sm.resonance_hz), rel=1e-12)
    assert data["seat"]["transmissibility_peak"] == pytest.approx(14.33, abs=0.01)
    assert data["seat"]["seat_factor"] == pytest.approx(float(sm.seat_factor), rel=1e-9)
    assert data["floor"]["aw"] == pytest.approx(float(sm.floor_aw), rel=1e-9)
    assert data["griffin"]["seat_frequency_amplifies"] is True  # 1.52 Hz, not the 9.43 Hz pan
    assert data["head"]["band"] is None and data["head"]["bands"] is None
    ratio = np.asarray(m.tyre_force_rms) / np.asarray(m.static_tyre_load)
    np.testing.assert_allclose(
        data["lift_off_probability"], rj.lift_off_probability(ratio), rtol=1e-9
    )
    assert len(data["travel_exceedance_probability"]) == 4
    assert err.count("warning:") == 1 and "tyre_lift_off = true" in err
    assert png.stat().st_size > 10_000


def test_text_warns_once(capsys):
    code, out, err = run(capsys, "comfort", "--road", "iso8608:D")
    assert code == 0
    # On stderr, as with --json: stdout is the report (issue 39).
    assert err.count("warning:") == 1 and "warning:" not in out and "no Annex C verdict" in out
    code, out, err = run(capsys, "comfort", "--road", "iso8608:A")
    assert "warning:" not in out + err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["comfort", "--travel", "0"], "--travel must be > 0"),
        (["comfort", "--travel", "nan"], "--travel must be > 0"),
        (["comfort", "--plot", "x.pdf"], "must end in .png"),
        (["comfort", "--plot", "/nonexistent_dir_rj/x.png"], "--plot"),
        (["simulate", "--road", "sine:0.001:0.8:sideways"], "REAR must be one of"),
    ],
)
def test_new_option_errors(capsys, argv, needle, tmp_path):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_simulate_warns_once_on_lift_off(capsys, tmp_path):
    out = tmp_path / "run.csv"
    argv = ["simulate", "--road", "iso8608:D", "--duration", "8", "--dt", "0.004", "--out"]
    code, _, err = run(capsys, *argv, str(out))
    assert code == 0 and err.count("warning:") == 1 and "tyre_lift_off = true" in err
    code, _, err = run(
        capsys, "simulate", "--road", "iso8608:A", "--duration", "8", "--out", str(out)
    )
    assert code == 0 and "warning:" not in err
