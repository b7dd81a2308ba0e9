"""Whole-body seat comfort (issue 16): fore-aft and lateral seat accelerations, total value,
exposure in the command line."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest
from helpers import G, frequency_response_reference, track_response_reference
from scipy.integrate import simpson

import ride_jax as rj
from ride_jax._app.cli import main
from ride_jax._design.columns import SEAT_AXIS_METRICS
from ride_jax._response.whole_body import seat_axes_aw, seat_total_value

# Lively pitch and roll (soft rear, seat high above the CG) so both terms of each axis matter.
CAR = rj.paper_vehicle().replace(h_seat=0.35, c_susp=[900.0, 900.0, 700.0, 700.0], c_tyre=80.0)


def test_seat_axis_rows_against_the_rigid_body_and_tilt_terms():
    """At each frequency: a_x = h theta'' - g theta, a_y = -h phi'' + g phi (independent numpy
    model, the terms written here), for a seat above and one below the CG."""
    f = np.array([0.3, 1.1, 1.4, 3.0, 9.0, 30.0])
    for h in (0.35, -0.2):
        car = CAR.replace(h_seat=h)
        got = np.asarray(rj.frequency_response(car, f, channels=("seat_acc_x", "seat_acc_y")))
        ref = frequency_response_reference(car, f, ("pitch", "roll"))
        w2 = (2 * np.pi * f)[:, None] ** 2
        theta, phi = ref[:, 0], ref[:, 1]
        want_x = h * (-w2 * theta) - G * theta
        want_y = -h * (-w2 * phi) + G * phi
        np.testing.assert_allclose(got[:, 0], want_x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(got[:, 1], want_y, rtol=1e-10, atol=1e-12)


def dense_axes_aw(car, road, speed) -> list[float]:
    """Wd x, Wd y and Wk z seat a_w with independent tracks: a 20 001-point Simpson rule in ln f
    of the numpy reference, the gravity-tilt term added here."""
    x = np.linspace(np.log(road.n_min * speed), np.log(road.n_max * speed), 20001)
    f = np.exp(x)
    h = track_response_reference(car, f, speed, ("pitch", "roll", "seat_acc"))
    w2 = (2 * np.pi * f)[:, None] ** 2
    hs = float(car.h_seat)
    ax = (-hs * w2 - G) * h[:, 0]  # (h theta'' - g theta) per metre of each track
    ay = (hs * w2 + G) * h[:, 1]  # (-h phi'' + g phi)
    az = h[:, 2]
    g_road = float(road.gd_n0) * (f / speed / 0.1) ** -2.0 / speed
    want = []
    for resp, wname in ((ax, "Wd"), (ay, "Wd"), (az, "Wk")):
        s = np.sum(np.abs(resp) ** 2, axis=-1)  # independent tracks: powers add
        w = np.abs(np.asarray(rj.weighting(wname, f))) ** 2
        want.append(float(np.sqrt(simpson(w * g_road * s * f, x=x))))
    return want


def test_seat_axes_aw_against_a_dense_numpy_integral():
    """Wd-weighted x and y and Wk-weighted z r.m.s. on an ISO 8608 road with independent tracks:
    the design-adapted grid against the dense reference, within 0.5 % (the grid's stated
    accuracy)."""
    road = rj.iso8608_road("C", tracks="independent")
    speed = 20.0
    got = np.asarray(seat_axes_aw(CAR, road, speed=speed))
    want = dense_axes_aw(CAR, road, speed)
    np.testing.assert_allclose(got, want, rtol=5e-3)
    # z is the seat's own Wk a_w.
    m = rj.ride_metrics(CAR, road, speed=speed)
    assert got[2] == pytest.approx(float(m.seat_aw), rel=1e-12)
    assert float(seat_total_value(got)) == pytest.approx(
        float(np.sqrt(np.sum(np.square(want)))), rel=5e-3
    )


def test_the_comfort_commands_program_loaded_or_traced(watch_exported_calls):
    """stationary_comfort (what `ride-jax comfort` reads): for a concrete design with the
    compilation cache on it runs the exported program (traced once per machine), under jit the
    traced one; both give the dense reference's seat axes, and the same numbers."""
    from ride_jax._response import whole_body as _whole_body

    calls = watch_exported_calls()
    road = rj.iso8608_road("C", tracks="independent")
    speed = 20.0
    loaded = _whole_body.stationary_comfort(CAR, road, speed=speed)
    traced = jax.jit(lambda v: _whole_body.stationary_comfort(v, road, speed=speed))(CAR)
    # Both calls go through exported_call; only the concrete one has concrete arguments (the
    # program it loads or writes is in the cache's exported/ folder).
    assert calls == [("stationary_comfort", True), ("stationary_comfort", False)]
    assert list(Path(jax.config.jax_compilation_cache_dir, "exported").glob("*.jax"))
    got = [float(loaded[k]) for k in ("seat_aw_x", "seat_aw_y", "seat_aw")]
    np.testing.assert_allclose(got, dense_axes_aw(CAR, road, speed), rtol=5e-3)
    for key, value in loaded.items():
        assert float(traced[key]) == pytest.approx(float(value), rel=1e-12), key


def test_the_comfort_program_by_either_solve():
    """`ride-jax comfort` takes the dense solve (REPORT_SOLVER, which compiles faster): both
    solves give every number of the program to round-off; an unknown solve is named."""
    from ride_jax._response import whole_body as _whole_body

    road = rj.iso8608_road("C", tracks="independent")
    sparse = _whole_body.stationary_comfort(CAR, road, speed=20.0)
    dense = _whole_body.stationary_comfort(CAR, road, speed=20.0, solver="dense")
    for key, value in sparse.items():
        assert float(dense[key]) == pytest.approx(float(value), rel=1e-11), key
    with pytest.raises(ValueError, match="solver must be one of sparse, dense, got 'lu'"):
        _whole_body.stationary_comfort(CAR, road, speed=20.0, solver="lu")


def test_h_seat_default_and_validation():
    v = rj.paper_vehicle()
    assert float(v.h_seat) == 0.0
    with pytest.raises(ValueError, match="h_seat"):
        rj.Vehicle(h_seat=float("nan"))
    # Default: the gravity tilt alone.
    f = np.array([0.7, 2.0])
    got = np.asarray(rj.frequency_response(v, f, channels=("seat_acc_x", "pitch")))
    np.testing.assert_allclose(got[:, 0], -G * got[:, 1], rtol=1e-12)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_comfort_json_seat_axes_and_exposure(capsys, tmp_path):
    """Frequency method: the axes equal the library's, the total value is ISO 2631-1 eq. 9 with
    k = 1, and the exposure block is A(8) = k a_w sqrt(T / 8) against 0.5 / 1.15 m/s^2."""
    png = tmp_path / "seat.png"
    argv = (
        "comfort",
        "--json",
        "--set",
        "h_seat=0.35",
        "--exposure-h",
        "4",
        "--seat-card",
        str(png),
    )
    code, out, _ = run(capsys, *argv)
    assert code == 0 and png.stat().st_size > 10_000
    data = json.loads(out)  # strict JSON: no NaN or Infinity
    json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    v = rj.paper_vehicle().replace(h_seat=0.35)
    road = rj.iso8608_road("C", tracks="isotropic", track_width=float(rj.vehicle_track_width(v)))
    aw = np.asarray(seat_axes_aw(v, road, speed=80 / 3.6))
    seat = data["seat"]
    np.testing.assert_allclose([seat["aw_x"], seat["aw_y"], seat["aw_z"]], aw, rtol=1e-10)
    assert seat["aw_z"] == seat["aw"]
    assert seat["total_value"] == pytest.approx(np.sqrt(np.sum(aw**2)), rel=1e-12)
    e = data["exposure"]
    assert e["exposure_h"] == 4.0
    a8 = max(1.4 * aw[0], 1.4 * aw[1], aw[2]) * np.sqrt(4 / 8)
    assert e["a8"] == pytest.approx(a8, rel=1e-10)
    want = "above limit value" if a8 > 1.15 else ("above action value" if a8 > 0.5 else "below")
    assert e["a8_verdict"].startswith(want)
    # eVDV = 1.4 a_w T^(1/4), T in s, times the axis multiplier.
    vdv = max(k * 1.4 * a * (4 * 3600) ** 0.25 for k, a in zip((1.4, 1.4, 1.0), aw, strict=True))
    assert e["vdv"] == pytest.approx(vdv, rel=1e-10)
    assert e["vdv_source"] == "estimated"
    # Annex B eq. B.1 at 4 h: 0.43-0.86 m/s^2 times sqrt(8 / 4).
    np.testing.assert_allclose(
        e["caution_zone_b1"], np.array([0.43, 0.86]) * np.sqrt(2), rtol=1e-12
    )
    assert e["msdv"] == pytest.approx(e["aw_wf"] * np.sqrt(4 * 3600), rel=1e-12)
    assert e["msdv_band_hz"] == pytest.approx([0.01 * 80 / 3.6, 10 * 80 / 3.6], rel=1e-12)


def test_time_method_seat_axes_agree_with_frequency_method(capsys):
    """A 120 s seeded random-road run against the stationary answer: each axis within 10 %
    (the statistical scatter of a 120 s record; x and y are low-frequency, few road lines)."""
    common = ("comfort", "--json", "--set", "h_seat=0.35", "--speed-kmh", "72")
    _, out_f, _ = run(capsys, *common)
    _, out_t, _ = run(capsys, *common, "--method", "time", "--duration", "125", "--dt", "0.004")
    freq, time = json.loads(out_f)["seat"], json.loads(out_t)["seat"]
    for key in ("aw_x", "aw_y", "aw_z", "total_value"):
        assert time[key] == pytest.approx(freq[key], rel=0.10), key
    assert time["x"]["aw"] == time["aw_x"] and time["x"]["vdv"] > 0
    e = json.loads(out_t)["exposure"]
    assert e["vdv_source"] == "measured"
    assert set(e["mtvv_exponential"]) == {"x", "y", "z"}


@pytest.mark.parametrize("value", ["0", "25", "nan", "-1"])
def test_exposure_h_errors(capsys, value):
    code, _, err = run(capsys, "comfort", "--exposure-h", value)
    assert code == 2
    assert "--exposure-h" in err and len(err.strip().splitlines()) == 1


def test_sweep_columns_and_problem_objective():
    """The seat-axis metrics of a sweep and the "seat_total_value" objective equal the library
    values; the objective's gradient as the optimiser takes it (forward mode, its solver)
    matches a central difference."""
    from helpers import central_difference

    road = rj.iso8608_road("C")
    speed = 20.0
    designs = rj.sample([rj.Parameter("h_seat", -0.2, 0.4)], 3, method="grid", vehicle=CAR)
    drive = rj.Condition(road=road, speed=speed)
    table = rj.evaluate(designs, drive, metrics=("seat_aw", *SEAT_AXIS_METRICS))
    for i, h in enumerate(np.asarray(designs.h_seat)):
        aw = np.asarray(seat_axes_aw(CAR.replace(h_seat=float(h)), road, speed=speed))
        got = [table[c][i] for c in ("seat_aw_x", "seat_aw_y", "seat_aw_z")]
        np.testing.assert_allclose(got, aw, rtol=1e-10)
        assert table["seat_total_value"][i] == pytest.approx(np.sqrt(np.sum(aw**2)), rel=1e-10)
        assert table["seat_aw_z"][i] == pytest.approx(table["seat_aw"][i], rel=1e-12)
    problem = rj.DesignProblem(
        variables=(rj.Parameter("k_seat", 5e3, 5e4),),
        scenarios=(rj.Scenario(speed_kmh=72.0),),
        vehicle=CAR,
        objective_kind="seat_total_value",
    )
    f = lambda k: float(problem.objective(CAR.replace(k_seat=k)))  # noqa: E731
    k0 = float(CAR.k_seat)
    aw = np.asarray(seat_axes_aw(CAR, problem.scenarios[0].road, speed=20.0))
    assert f(k0) == pytest.approx(np.sqrt(np.sum(aw**2)), rel=1e-10)
    import jax

    from ride_jax._design.optimise import SOLVER

    solver = SOLVER["lbfgs"]
    objective = lambda k: problem.evaluate(CAR.replace(k_seat=k), solver=solver)[0]  # noqa: E731
    assert float(objective(k0)) == pytest.approx(f(k0), rel=1e-11)
    grad = jax.jacfwd(objective)(k0)
    assert float(grad) == pytest.approx(central_difference(f, k0), rel=1e-5)


def test_seat_plots(tmp_path, capsys):
    """The per-axis PSD plots what seat_axes_psd gives, whose area is the axes' a_w; the card and
    comfort --seat-card write a PNG; a bad --seat-card path is refused before any work."""
    road = rj.iso8608_road("C")
    f = np.geomspace(0.2, 200.0, 4000)
    freq, psd = rj.seat_axes_psd(CAR, road, f, speed=20.0)
    aw = np.asarray(seat_axes_aw(CAR, road, speed=20.0))
    # A dense trapezoid of the plotted curves recovers each axis a_w (band 0.2-200 Hz of the
    # road's 0.2-200 Hz at 20 m/s), to 1 %.
    area = [np.sqrt(np.trapezoid(psd[a], freq)) for a in ("x", "y", "z")]
    np.testing.assert_allclose(area, aw, rtol=1e-2)
    ax = rj.plot_seat_axes_psd((freq, psd), aw=dict(zip("xyz", aw, strict=True)), ax=None)
    line_data = [np.asarray(line.get_ydata()) for line in ax.axes[0].get_lines()]
    np.testing.assert_allclose(line_data[0], psd["x"], rtol=1e-12)
    seat = {
        "aw_x": aw[0],
        "aw_y": aw[1],
        "aw_z": aw[2],
        "total_value": float(np.sqrt(np.sum(aw**2))),
    }
    seat["total_value_band"] = rj.comfort_band(seat["total_value"]).main
    out = rj.plot_seat_comfort((freq, psd), seat, tmp_path / "card.png", seat_frequency_hz=9.4)
    assert out.stat().st_size > 10_000
    code, _, err = run(capsys, "comfort", "--seat-card", str(tmp_path / "card.pdf"))
    assert code == 2 and "--seat-card" in err
