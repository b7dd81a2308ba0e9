"""Model calibration (rj.fit, ride-jax fit) against data made by an independent reference model.

The "measured" histories come from tests/helpers.py: the car's equations written again from the
element definitions and stepped by ``scipy.signal.lsim`` (first-order hold, as ride_jax's exact
discretisation), with 3 % white sensor noise; the wheel inputs are a sum of sines written here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.stats
from helpers import bump_stops_reference, lsim_reference

import ride_jax as rj
from ride_jax._app.cli import main
from ride_jax._design import fit as _fit

CAR = rj.paper_vehicle()
# The truth: springs and dampers moved 15-25 % off the paper's (the fit starts from the paper's).
TRUTH = CAR.replace(
    k_susp=[18000.0, 18000.0, 12750.0, 12750.0], c_susp=[160.0, 160.0, 250.0, 250.0]
)
TRUE = {
    "k_susp_front": 18000.0,
    "k_susp_rear": 12750.0,
    "c_susp_front": 160.0,
    "c_susp_rear": 250.0,
}
VARY = (
    "k_susp_front=5000:60000",
    "k_susp_rear=5000:60000",
    "c_susp_front=50:2000",
    "c_susp_rear=50:2000",
)
CHANNELS = ("seat_acc", "bounce_acc", "pitch_acc", "roll_acc")
DT, DURATION, SPEED = 0.005, 6.0, 15.0
T = np.arange(int(round(DURATION / DT)) + 1) * DT
NOISE = 0.03  # sensor noise, fraction of each channel's r.m.s.


def _wheel_inputs(t):
    """Two random-phase tracks (sum of sines 0.5-20 Hz, faded in), the rear wheels delayed."""
    rng = np.random.default_rng(12)
    f = np.geomspace(0.5, 20.0, 30)
    phase = rng.uniform(0, 2 * np.pi, (2, f.size))
    delay = float(CAR.l_front + CAR.l_rear) / SPEED

    def track(tt, side):
        tt = np.maximum(tt, 0.0)
        s = np.sin(2 * np.pi * f[None, :] * tt[:, None] + phase[side][None, :])
        return (0.003 / f * s).sum(axis=1) * (1 - np.exp(-tt / 1.0))

    return np.stack([track(t, 0), track(t, 1), track(t - delay, 1), track(t - delay, 0)], axis=1)


U = _wheel_inputs(T)
CLEAN = lsim_reference(TRUTH, T, U, CHANNELS)  # (n, 4), independent of ride_jax
SCALE = np.sqrt(np.mean(CLEAN**2, axis=0))


def _measured(seed):
    rng = np.random.default_rng(seed)
    noisy = CLEAN + NOISE * SCALE * rng.standard_normal(CLEAN.shape)
    return {c: noisy[:, i] for i, c in enumerate(CHANNELS)}


@pytest.fixture(scope="module")
def first():
    return rj.fit(_measured(0), VARY, t=T, wheel_inputs=U, vehicle=CAR)


def test_estimates_within_three_percent_and_three_standard_errors(first):
    assert first.converged, first.reason
    assert first.names == tuple(TRUE)
    for name, truth in TRUE.items():
        est, se = first.estimates[name], first.std_errors[name]
        assert abs(est / truth - 1) < 0.03, (name, est)
        assert abs(est - truth) < 3 * se, (name, est, se)
        assert 0 < se < 0.01 * truth  # informative, not degenerate
    corr = first.correlation
    np.testing.assert_allclose(np.diag(corr), 1.0, rtol=1e-12)
    np.testing.assert_allclose(corr, corr.T, rtol=0, atol=1e-12)
    # The residual is the noise: its r.m.s. per channel is the 3 % put in (to sampling error).
    for i, c in enumerate(CHANNELS):
        assert first.residual_rms[c] == pytest.approx(NOISE * SCALE[i], rel=0.08)
    assert not first.warnings


def test_standard_errors_match_a_finite_difference_jacobian_of_the_reference(first):
    """(J^T J)^-1 s^2 with J by central differences of the reference model's residuals."""
    y = np.stack([first.measured[c] for c in CHANNELS], axis=1)
    w = 1.0 / np.sqrt(np.mean(y**2, axis=0))
    names = first.names
    p0 = np.array([first.estimates[n] for n in names])

    def residual(p):
        v = CAR.replace(k_susp=[p[0], p[0], p[1], p[1]], c_susp=[p[2], p[2], p[3], p[3]])
        return ((lsim_reference(v, T, U, CHANNELS) - y) * w).ravel()

    r0 = residual(p0)
    J = np.empty((r0.size, p0.size))
    for j in range(p0.size):
        h = 1e-5 * p0[j]  # the residual is smooth: a relative step well above round-off
        dp = np.zeros_like(p0)
        dp[j] = h
        J[:, j] = (residual(p0 + dp) - residual(p0 - dp)) / (2 * h)
    s2 = r0 @ r0 / (r0.size - p0.size)
    se = np.sqrt(np.diag(s2 * np.linalg.inv(J.T @ J)))
    for j, n in enumerate(names):
        assert first.std_errors[n] == pytest.approx(se[j], rel=1e-3), n
    # The optimum is a stationary point of the reference's cost: J^T r ~ 0 against |J||r|.
    g = J.T @ r0
    assert np.all(np.abs(g) < 1e-5 * np.linalg.norm(J, axis=0) * np.linalg.norm(r0))


def test_intervals_cover_the_truth_over_twenty_seeds_with_one_program(first):
    compiled = _fit._fit_jit._cache_size()
    z = scipy.stats.norm.ppf(0.975)
    covered = dict.fromkeys(TRUE, 0)
    for seed in range(1, 21):
        res = rj.fit(_measured(seed), VARY, t=T, wheel_inputs=U, vehicle=CAR)
        assert res.converged, (seed, res.reason)
        for name, truth in TRUE.items():
            covered[name] += abs(res.estimates[name] - truth) <= z * res.std_errors[name]
            assert res.interval(name)[0] <= res.estimates[name] <= res.interval(name)[1]
    assert all(k >= 16 for k in covered.values()), covered  # >= 80 % (95 % nominal)
    assert _fit._fit_jit._cache_size() == compiled  # new measurements: the same program


def test_fit_on_a_road_matches_the_same_road_as_wheel_inputs():
    """A road given as a Road is sampled under the wheels as simulate samples it."""
    road = rj.SineRoad(amplitude=0.01, frequency_hz=1.7)
    truth = CAR.replace(k_seat=16000.0, c_seat=80.0)
    resp = rj.simulate(truth, road, speed=SPEED, duration=3.0, dt=DT, channels=("seat_acc",))
    measured = {"seat_acc": np.asarray(resp["seat_acc"])}
    vary = ("k_seat=5000:50000", "c_seat=10:500")
    on_road = rj.fit(measured, vary, t=np.asarray(resp.t), road=road, speed=SPEED, vehicle=CAR)
    on_wheels = rj.fit(
        measured, vary, t=np.asarray(resp.t), wheel_inputs=np.asarray(resp.road), vehicle=CAR
    )
    assert on_road.converged
    assert on_road.estimates["k_seat"] == pytest.approx(16000.0, rel=1e-6)
    assert on_road.estimates["c_seat"] == pytest.approx(80.0, rel=1e-6)
    for name in on_road.names:
        assert on_wheels.estimates[name] == pytest.approx(on_road.estimates[name], rel=1e-6)
    assert float(on_road.vehicle.k_seat) == pytest.approx(on_road.estimates["k_seat"])


def test_correlated_parameters_are_named_in_a_warning():
    corr = np.array([[1.0, 0.97], [0.97, 1.0]])
    params = rj.Parameter("k_seat", 1e3, 1e5), rj.Parameter("c_seat", 1.0, 1e3)
    lines = _fit._warnings(("k_seat", "c_seat"), {"k_seat": 1e4, "c_seat": 1e3}, params, corr)
    assert "k_seat and c_seat correlate at +0.970" in lines[0]
    assert "c_seat = 1000 is at a bound" in lines[1]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (dict(t=T * np.linspace(1, 1.01, T.size)), "equally spaced"),
        (dict(t=T + 1.0), "start at 0"),
        (dict(measured={"seat_acc_z": CLEAN[:, 0]}), "not one of"),
        (dict(measured={"seat_acc": CLEAN[:, 0] * np.nan}), "NaN"),
        (dict(measured={"seat_acc": 0 * CLEAN[:, 0]}), "zero over the fitted window"),
        (dict(vary=("l_front=0.5:2",), road=rj.SineRoad(), wheel_inputs=None, speed=10.0), "road"),
        (dict(wheel_inputs=U[:10]), "shape"),
    ],
)
def test_bad_input_is_refused_before_tracing(change, match):
    kw = dict(measured={"seat_acc": CLEAN[:, 0]}, vary=("c_seat=10:500",), t=T, wheel_inputs=U)
    kw.update(change)
    with pytest.raises(ValueError, match=match):
        rj.fit(kw.pop("measured"), kw.pop("vary"), **kw)


# --- a nonlinear vehicle: bump stops on a bump ---------------------------------------------------

STOP_GAP, STOP_DT = 0.02, 0.002
STOP_T = np.arange(int(round(1.2 / STOP_DT)) + 1) * STOP_DT
STOP_BASE = CAR.replace(bump_stop_gap=STOP_GAP, bump_stop_k=60000.0)
STOP_TRUE = {"k_susp": 17500.0, "c_susp": 240.0, "bump_stop_k": 90000.0}


def _bump_inputs(t):
    """A 7 cm half-sine bump 0.6 m long at 10 m/s (left track 10 % higher), the rear wheels a
    wheelbase later, on a faint sum-of-sines texture."""
    rng = np.random.default_rng(5)
    f = np.geomspace(0.7, 15.0, 20)
    phase = rng.uniform(0, 2 * np.pi, (2, f.size))
    speed, delay = 10.0, float(CAR.l_front + CAR.l_rear) / 10.0

    def track(tt, side):
        s = np.clip(speed * tt - 2.0, 0.0, 0.6)
        bump = 0.07 * np.sin(np.pi * s / 0.6) * (1.1 if side == 0 else 1.0)
        texture = 0.001 / f * np.sin(2 * np.pi * f * np.maximum(tt, 0)[:, None] + phase[side])
        return bump + texture.sum(axis=1)

    return np.stack([track(t, 0), track(t, 1), track(t - delay, 1), track(t - delay, 0)], axis=1)


def test_nonlinear_fit_recovers_bump_stop_stiffness_from_a_reference_with_stops():
    """Springs, dampers and the bump-stop rate of a car whose stops engage on a bump, from
    seat and body accelerations made by an independent DOP853 model of the stops with 3 %
    noise: the nonlinear path (Tsit5, forward-mode Jacobian) estimates within 3 % and 3 SE."""
    U = _bump_inputs(STOP_T)
    truth = STOP_BASE.replace(
        k_susp=STOP_TRUE["k_susp"], c_susp=STOP_TRUE["c_susp"], bump_stop_k=STOP_TRUE["bump_stop_k"]
    )
    channels = ("seat_acc", "bounce_acc", "pitch_acc", "roll_acc")
    force = [f"bump_stop_force_{i}" for i in range(1, 5)]
    ref = bump_stops_reference(
        truth, STOP_T, U, STOP_GAP, STOP_TRUE["bump_stop_k"], (*channels, *force)
    )
    assert np.all(ref[:, 4:].max(axis=0) > 3000.0)  # every stop engages, hard
    clean = ref[:, :4]
    scale = np.sqrt(np.mean(clean**2, axis=0))
    noisy = clean + NOISE * scale * np.random.default_rng(0).standard_normal(clean.shape)
    vary = ("k_susp=5000:60000", "c_susp=50:2000", "bump_stop_k=10000:1e6")
    res = rj.fit(
        {c: noisy[:, i] for i, c in enumerate(channels)},
        vary,
        t=STOP_T,
        wheel_inputs=U,
        vehicle=STOP_BASE,
    )
    assert res.converged, res.reason
    for name, truth_value in STOP_TRUE.items():
        est, se = res.estimates[name], res.std_errors[name]
        assert abs(est / truth_value - 1) < 0.03, (name, est)
        assert abs(est - truth_value) < 3 * se, (name, est, se)
        assert 0 < se < 0.01 * truth_value
    for i, c in enumerate(channels):  # the residual is the noise put in
        assert res.residual_rms[c] == pytest.approx(NOISE * scale[i], rel=0.1)
    assert float(res.vehicle.bump_stop_k[0]) == pytest.approx(res.estimates["bump_stop_k"])


def test_cli_fit_json_vehicle_file_and_plot(tmp_path, capsys):
    data = tmp_path / "drive.csv"
    y = _measured(3)
    cols = {"t": T, **y, **{f"road_{i + 1}": U[:, i] for i in range(4)}}
    header = ",".join(cols)
    np.savetxt(
        data,
        np.column_stack(list(cols.values())),
        delimiter=",",
        header=header,
        comments="",
        fmt="%.12g",
    )
    out, png = tmp_path / "fitted.toml", tmp_path / "fit.png"
    argv = ["fit", "--data", str(data), *(a for v in VARY for a in ("--vary", v))]
    code = main([*argv, "--out", str(out), "--plot", str(png), "--json"])
    text, err = capsys.readouterr()
    assert code == 0, err
    got = json.loads(text)
    assert {"estimates", "std_errors", "correlation", "residual_rms", "converged"} <= set(got)
    assert got["converged"] is True
    ref = rj.fit(y, VARY, t=T, wheel_inputs=U, vehicle=CAR)
    for name in TRUE:
        assert got["estimates"][name] == pytest.approx(ref.estimates[name], rel=1e-8)
        assert got["std_errors"][name] == pytest.approx(ref.std_errors[name], rel=1e-6)
    assert set(got["residual_rms"]) == set(CHANNELS)
    fitted = rj.load_vehicle(out)
    np.testing.assert_allclose(
        np.asarray(fitted.k_susp),
        [got["estimates"]["k_susp_front"]] * 2 + [got["estimates"]["k_susp_rear"]] * 2,
        rtol=1e-12,
    )
    assert png.stat().st_size > 10_000
    # A user error: one line, exit 2, nothing written.
    bad = tmp_path / "bad.toml"
    code = main(
        ["fit", "--data", str(data), "--vary", "c_seat=10:500", "--dt", "0.01", "--out", str(bad)]
    )
    _, err = capsys.readouterr()
    assert code == 2 and "differs from the step" in err and not bad.exists()
