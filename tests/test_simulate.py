"""Time-domain simulator against scipy.signal.lsim, |H(j w)|, quadrature and finite differences."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import lsim_reference

import ride_jax as rj
from ride_jax._response import simulate as _simulate

CAR = rj.paper_vehicle()
SPEED = 80 / 3.6  # m/s, the paper's 80 km/h
WHEELBASE = float(CAR.wheelbase)
ACC = ("seat_acc", "head_acc")
# One run shape shared by most tests, so each compiled program is reused (compiles dominate).
RUN = dict(speed=SPEED, duration=2.0, dt=2e-3)


def batch_of(*vehicles):
    return jax.tree.map(lambda *x: jnp.stack(x), *vehicles)


# Designs for the fast path: the paper's car, a softer one with a shorter wheelbase (so each
# design gets its own wheel inputs), an overdamped one (real eigenvalues: the modal basis pairs
# them into 2 x 2 blocks) and one with tyre damping (road velocity enters; lsim's hold of u'
# differs from the exact slope, so it is checked against the dense stepper only).
DESIGNS = [
    CAR,
    CAR.replace(k_susp=[12000.0, 12500.0, 16000.0, 17000.0], l_front=1.1, c_seat=120.0),
    CAR.replace(c_susp=8000.0, c_seat=5000.0),
    CAR.replace(c_tyre=300.0),
]


@pytest.mark.parametrize(
    "road",
    [rj.SineRoad(), rj.EventRoad(height=0.05, length=0.5, position=1.0)],
    ids=["paper-sine", "half-sine-bump"],
)
def test_simulate_matches_lsim(road):
    resp = rj.simulate(CAR, road, **RUN)
    t, U = np.asarray(resp.t), np.asarray(resp.road)
    names = ACC + ("bounce", "pitch", "roll", "z_wheel_1", "susp_defl_3")
    ref = lsim_reference(CAR, t, U, names)
    for i, c in enumerate(names):
        peak = np.max(np.abs(ref[:, i]))
        assert np.max(np.abs(np.asarray(resp[c]) - ref[:, i])) <= 1e-6 * peak, c


def test_loaded_program_matches_lsim_and_the_traced_one(watch_exported_calls):
    """A concrete run with the compilation cache on goes through the program traced once per
    machine (ride_jax._app.cache.exported_call): lsim's answer, and the traced program's numbers."""
    calls = watch_exported_calls()
    road = rj.EventRoad(height=0.05, length=0.5, position=1.0)
    resp = rj.simulate(CAR, road, **RUN, channels=ACC)
    traced = jax.jit(lambda v: rj.simulate(v, road, **RUN, channels=ACC).channels)(CAR)
    # Both calls go through exported_call; only the first has concrete arguments (the program
    # it loads or writes is in the cache's exported/ folder); the second is a plain call.
    assert calls == [("simulate", True), ("simulate", False)]
    assert list(Path(jax.config.jax_compilation_cache_dir, "exported").glob("*.jax"))
    t, U = np.asarray(resp.t), np.asarray(resp.road)
    ref = lsim_reference(CAR, t, U, ACC)
    for i, c in enumerate(ACC):
        peak = np.max(np.abs(ref[:, i]))
        assert np.max(np.abs(np.asarray(resp[c]) - ref[:, i])) <= 1e-6 * peak, c
        np.testing.assert_allclose(
            np.asarray(traced[c]), np.asarray(resp[c]), rtol=0, atol=1e-12 * peak
        )


@pytest.mark.parametrize(
    "road",
    [rj.SineRoad(), rj.EventRoad(height=0.03, length=0.4, position=2.0)],
    ids=["sine", "bump"],
)
def test_metrics_match_lsim_and_dense(road):
    t_start = 0.5
    batch = batch_of(*DESIGNS)
    modal = rj.simulate_metrics(batch, road, method="modal", t_start=t_start, **RUN)
    if isinstance(road, rj.SineRoad):  # the dense stepper once (it is checked by lsim below too)
        dense = rj.simulate_metrics(batch, road, method="dense", t_start=t_start, **RUN)
        for c in ACC:
            np.testing.assert_allclose(modal.rms[c], dense.rms[c], rtol=1e-9)
            np.testing.assert_allclose(modal.peak[c], dense.peak[c], rtol=1e-9)
    t = np.arange(1001) * RUN["dt"]
    for b, car in enumerate(DESIGNS):
        if float(car.c_tyre[0]) > 0:
            continue
        U = np.asarray(rj.wheel_inputs(road, car, speed=SPEED, t=t))
        y = lsim_reference(car, t, U, ACC)[t >= t_start]
        for i, c in enumerate(ACC):
            peak = np.max(np.abs(y[:, i]))
            assert abs(float(modal.peak[c][b]) - peak) <= 1e-6 * peak
            assert abs(float(modal.rms[c][b]) - np.sqrt(np.mean(y[:, i] ** 2))) <= 1e-6 * peak


def frequency_response(vehicle, freq_hz, channels, speed):
    """Numpy reference: y / (road height) for identical tracks, rear delayed by L / v."""
    A, B, C, D = (np.asarray(m) for m in rj.state_space(vehicle))
    idx = [rj.CHANNELS.index(c) for c in channels]
    out = []
    delay = float(vehicle.wheelbase) / speed
    for f in np.atleast_1d(freq_hz):
        s = 2j * np.pi * f
        G = C[idx] @ np.linalg.solve(s * np.eye(20) - A, B) + D[idx]  # (n_ch, 8)
        G_u = G[:, :4] + s * G[:, 4:]  # road velocity is s times the height
        weights = np.array([1, 1, np.exp(-s * delay), np.exp(-s * delay)])
        out.append(G_u @ weights)
    return np.array(out)  # (n_f, n_ch)


def test_steady_state_amplitude_matches_transfer_function():
    channels = ("seat_acc", "head_acc", "bounce", "pitch", "roll", "z_wheel_1", "z_wheel_3")
    road = rj.SineRoad(amplitude=0.001, frequency_hz=0.8)
    dt, duration = 2e-3, 110.0
    resp = rj.simulate(CAR, road, speed=SPEED, duration=duration, dt=dt, channels=channels)
    t = np.asarray(resp.t)
    last = t >= duration - 10.0  # 8 whole periods, transient decayed (slowest mode e^-0.13 t)
    omega = 2 * np.pi * 0.8
    basis = np.stack([np.sin(omega * t[last]), np.cos(omega * t[last]), np.ones(last.sum())], 1)
    H = frequency_response(CAR, 0.8, channels, SPEED)[0]
    for i, c in enumerate(channels):
        coef, *_ = np.linalg.lstsq(basis, np.asarray(resp[c])[last], rcond=None)
        amplitude = np.hypot(coef[0], coef[1])
        expected = 0.001 * abs(H[i])
        assert amplitude == pytest.approx(expected, rel=1e-4), c


def test_seat_rms_on_class_c_matches_frequency_domain_quadrature():
    road = rj.iso8608_road("C")
    m = rj.simulate_metrics(
        CAR,
        road,
        speed=SPEED,
        duration=220.0,
        dt=2e-3,
        key=jax.random.key(3),
        t_start=20.0,
        channels=("seat_acc", "bounce"),
    )
    # Temporal PSD G(f) = G_d(f / v) / v on the road's band; quadrature on a fine log grid.
    f = np.geomspace(0.01 * SPEED, 10 * SPEED, 20000)
    G = 256e-6 * (f / SPEED / 0.1) ** -2.0 / SPEED
    H = frequency_response(CAR, f, ("seat_acc", "bounce"), SPEED)
    for i, c in enumerate(("seat_acc", "bounce")):
        ref = np.sqrt(np.trapezoid(np.abs(H[:, i]) ** 2 * G, f))
        assert float(m.rms[c]) == pytest.approx(ref, rel=0.05), c


def rms_seat(vehicle, method="dense", via="metrics"):
    if via == "metrics":
        return rj.simulate_metrics(vehicle, rj.SineRoad(), method=method, **RUN).rms["seat_acc"]
    y = rj.simulate(vehicle, rj.SineRoad(), channels=ACC, **RUN)["seat_acc"]
    return jnp.sqrt(jnp.mean(y**2))


@pytest.mark.parametrize("method, via", [("dense", "simulate"), ("modal", "metrics")])
def test_gradients_match_central_differences(method, via):
    f = lambda v: rms_seat(v, method, via)  # noqa: E731  (reuses the compiled program)
    grad = jax.grad(lambda v: rms_seat(v, method, via))(CAR)
    for name in rj.FIELD_NAMES:  # every field differentiates to a finite value
        assert np.all(np.isfinite(np.asarray(getattr(grad, name)))), name
    for name in ("c_susp", "k_susp", "k_seat", "c_seat"):
        value = np.asarray(getattr(CAR, name))
        # Directional derivative along a relative change of the whole field.
        analytic = float(np.sum(np.asarray(getattr(grad, name)) * value))
        # The scan's round-off (~1e-12 relative over 1000 steps) rules out sqrt(machine eps):
        # a relative step of 1e-3 keeps both round-off and the O(eps^2) truncation below 1e-7.
        eps = 1e-3
        up = f(CAR.replace(**{name: value * (1 + eps)}))
        down = f(CAR.replace(**{name: value * (1 - eps)}))
        fd = float(up - down) / (2 * eps)
        assert analytic == pytest.approx(fd, rel=1e-5), name


def test_vmap_equals_loop_over_vehicles_and_roads():
    dampers = jnp.array([50.0, 400.0, 900.0, 2000.0])
    f = lambda c: rj.simulate_metrics(CAR.replace(c_seat=c), rj.SineRoad(), **RUN).rms["seat_acc"]  # noqa: E731
    looped = np.array([float(f(c)) for c in dampers])
    np.testing.assert_allclose(jax.vmap(f)(dampers), looped, rtol=1e-10)
    batched = rj.simulate_metrics(CAR.replace(c_seat=dampers), rj.SineRoad(), **RUN)
    np.testing.assert_allclose(batched.rms["seat_acc"], looped, rtol=1e-10)
    # Over roads: random ISO 8608 realisations (keys).
    keys = jax.random.split(jax.random.key(0), 3)
    g = lambda k: rj.simulate(CAR, rj.iso8608_road("B"), key=k, channels=ACC, **RUN)["seat_acc"]  # noqa: E731
    looped = np.stack([g(k) for k in keys])
    np.testing.assert_allclose(jax.vmap(g)(keys), looped, rtol=0, atol=1e-12 * np.abs(looped).max())


def test_second_call_does_not_recompile():
    kw = RUN
    rj.simulate(CAR, rj.SineRoad(), **kw)
    rj.simulate_metrics(CAR, rj.SineRoad(), **kw)
    n_sim = _simulate._simulate_jit._cache_size()
    n_met = _simulate._metrics_jit._cache_size()
    rj.simulate(CAR.replace(k_susp=20000.0), rj.SineRoad(amplitude=0.002), **kw)
    rj.simulate_metrics(CAR.replace(c_seat=99.0), rj.SineRoad(frequency_hz=1.3), **kw)
    rj.simulate_metrics(CAR, rj.SineRoad(), **{**kw, "speed": 10.0})  # speed is traced
    rj.simulate_metrics(CAR, rj.SineRoad(), **{**kw, "dt": 1.9e-3, "duration": 1.9})  # so is dt
    assert _simulate._simulate_jit._cache_size() == n_sim
    assert _simulate._metrics_jit._cache_size() == n_met


def test_response_shapes_and_channel_access():
    batch = CAR.replace(c_seat=jnp.array([[50.0, 60.0], [80.0, 90.0]]))
    resp = rj.simulate(batch, rj.SineRoad(), channels=ACC, **RUN)
    assert resp.t.shape == (1001,)
    assert resp["seat_acc"].shape == (2, 2, 1001)
    assert resp.road.shape == (2, 2, 1001, 4)
    assert resp.names == ACC
    np.testing.assert_allclose(resp.t[-1], 2.0)
    np.testing.assert_allclose(
        resp["seat_acc"][1, 0],
        rj.simulate(CAR.replace(c_seat=80.0), rj.SineRoad(), channels=ACC, **RUN)["seat_acc"],
        rtol=0,
        atol=1e-12,
    )
    with pytest.raises(KeyError, match="not in this response"):
        resp["pitch"]


def test_starts_in_static_equilibrium_on_the_road():
    # A flat profile raised by 5 cm: the car sits on it at rest, nothing moves.
    x = np.linspace(0.0, 50.0, 11)
    road = rj.profile_road(x, np.full(11, 0.05))
    resp = rj.simulate(CAR, road, **{**RUN, "speed": 10.0})
    np.testing.assert_allclose(resp["bounce"], 0.05, atol=1e-12)
    np.testing.assert_allclose(resp["seat_acc"], 0.0, atol=1e-9)


KW = RUN


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(dt=0.0), "dt must be > 0"),
        (dict(dt=-1e-3), "dt must be > 0"),
        (dict(duration=0.0), "duration must be > 0"),
        (dict(duration=-2.0), "duration must be > 0"),
        (dict(speed=0.0), "speed must be > 0"),
        (dict(speed=-5.0), "speed must be > 0"),
        (dict(duration=1e-3), "duration must be >= dt"),
        (dict(channels=("seat_accel",)), "unknown channel 'seat_accel'"),
    ],
)
def test_bad_run_arguments(change, match):
    for fn in (rj.simulate, rj.simulate_metrics):
        with pytest.raises(ValueError, match=match):
            fn(CAR, rj.SineRoad(), **{**KW, **change})


def test_bad_roads():
    with pytest.raises(ValueError, match="unknown ISO 8608 road class 'Z'"):
        rj.iso8608_road("Z")
    with pytest.raises(ValueError, match="amplitude must be >= 0"):
        rj.SineRoad(amplitude=-0.001)
    with pytest.raises(ValueError, match="key is required"):
        rj.simulate(CAR, rj.iso8608_road("C"), **KW)
    with pytest.raises(ValueError, match="NaN"):
        rj.profile_road([0.0, 1.0, 2.0], [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        rj.profile_road([0.0, 2.0, 1.0], [0.0, 0.0, 0.0])
    short = rj.profile_road(np.linspace(0, 40, 21), np.zeros(21))  # run needs 44.4 + 2.5 m
    for fn in (rj.simulate, rj.simulate_metrics):
        with pytest.raises(ValueError, match="speed \\* duration \\+ wheelbase"):
            fn(CAR, short, **KW)


def test_memory_guard_points_to_streaming_metrics():
    with pytest.raises(ValueError, match="simulate_metrics"):
        rj.simulate(CAR, rj.SineRoad(), speed=SPEED, duration=30.0, dt=1e-3, max_bytes=1e6)
    # 10 000 designs x 30 s x 1 ms would be ~70 GB of history: refused before any work.
    many = CAR.replace(c_seat=jnp.linspace(20.0, 500.0, 10_000))
    with pytest.raises(ValueError, match="simulate_metrics"):
        rj.simulate(many, rj.SineRoad(), speed=SPEED, duration=30.0, dt=1e-3)


def test_t_start_outside_the_run():
    with pytest.raises(ValueError, match="t_start must be in"):
        rj.simulate_metrics(CAR, rj.SineRoad(), t_start=3.0, **KW)


def test_cli_simulate_writes_csv_npz_and_png(tmp_path):
    from ride_jax._app.cli import main

    csv = tmp_path / "bump.csv"
    args = ["--road", "bump:0.05:0.5", "--speed-kmh", "72", "--duration", "2", "--dt", "0.002"]
    assert main(["simulate", *args, "--out", str(csv), "--plot", "--set", "c_seat=80"]) == 0
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:7] == ["t", "head_acc", "body_acc", "seat_acc", "bounce", "pitch", "roll"]
    assert set(rj.CHANNELS) <= set(header)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    ref = rj.simulate(
        CAR.replace(c_seat=80.0),
        rj.EventRoad(height=0.05, length=0.5),
        channels=ACC,
        **{**RUN, "speed": 20.0},  # 72 km/h
    )
    col = header.index("seat_acc")
    peak = np.max(np.abs(ref["seat_acc"]))
    np.testing.assert_allclose(table[:, col], ref["seat_acc"], rtol=0, atol=1e-8 * peak)
    assert (tmp_path / "bump.png").stat().st_size > 10_000
    npz = tmp_path / "road.npz"
    assert main(["simulate", "--road", "iso8608:B:4", "--duration", "1", "--out", str(npz)]) == 0
    with np.load(npz) as data:
        assert data["seat_acc"].shape == (1001,) and data["road_1"].shape == (1001,)


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--dt", "0"], "dt must be > 0"),
        (["--duration", "-1"], "duration must be > 0"),
        (["--speed-kmh", "0"], "speed-kmh must be > 0"),
        (["--road", "iso8608:Q"], "unknown ISO 8608 road class"),
        (["--road", "sine:-0.001:0.8"], "amplitude must be >= 0"),
        (["--out", "x.txt"], "must end in .csv or .npz"),
    ],
)
def test_cli_simulate_bad_input_exits_2(argv, match, tmp_path, capsys):
    from ride_jax._app.cli import main

    argv = ["--out", str(tmp_path / "r.csv"), *argv]
    assert main(["simulate", *argv]) == 2
    assert match in capsys.readouterr().err


def lsim_metrics(car, road, t, t_start=0.0):
    """R.m.s. and peak of seat and head acceleration over t >= t_start by scipy.signal.lsim."""
    U = np.asarray(rj.wheel_inputs(road, car, speed=SPEED, t=t))
    y = lsim_reference(car, t, U, ACC)[t >= t_start - 1e-12]
    return np.sqrt(np.mean(y**2, axis=0)), np.max(np.abs(y), axis=0)


@pytest.mark.parametrize("n", [3, 75, 1001], ids=["shorter-than-a-block", "75", "1001"])
def test_block_kernel_matches_lsim_for_lengths_off_the_block(n):
    # The modal path steps _simulate.BLOCK_STEPS samples per matrix product in chunks of
    # CHUNK_BLOCKS blocks; none of these lengths is a multiple of either, so the padded tail
    # must drop out. Designs: the paper's car, a per-design wheelbase (its own road), and
    # overdamped modes (real eigenvalue pairs).
    cars = DESIGNS[:3]
    assert n % _simulate.BLOCK_STEPS and n % (_simulate.BLOCK_STEPS * _simulate.CHUNK_BLOCKS)
    dt = RUN["dt"]
    t = np.arange(n) * dt
    t_start = 0.0 if n < 100 else 0.5
    road = rj.SineRoad()
    m = rj.simulate_metrics(
        batch_of(*cars), road, speed=SPEED, duration=(n - 1) * dt, dt=dt, t_start=t_start
    )
    for b, car in enumerate(cars):
        rms, peak = lsim_metrics(car, road, t, t_start)
        for i, c in enumerate(ACC):
            assert float(m.rms[c][b]) == pytest.approx(rms[i], rel=1e-10), (b, c)
            assert float(m.peak[c][b]) == pytest.approx(peak[i], rel=1e-10), (b, c)


def test_block_kernel_error_bounded_for_a_lightly_damped_design():
    # Almost no damping: the block transition P^L of the slowest-decaying mode has modulus
    # within 1e-4 of 1, so a round-off error in it would grow over the 1250 blocks of this run
    # instead of decaying. 40 s at 4 ms against lsim.
    car = CAR.replace(c_susp=0.5, c_seat=0.5)
    dt, duration = 4e-3, 40.0
    A = np.asarray(rj.state_space(car).A)
    decay = np.exp(np.max(np.linalg.eigvals(A).real) * _simulate.BLOCK_STEPS * dt)
    assert 1 - 1e-4 < decay < 1
    t = np.arange(10001) * dt
    road = rj.EventRoad(height=0.02, length=0.5, position=1.0)
    m = rj.simulate_metrics(car, road, speed=SPEED, duration=duration, dt=dt)
    rms, peak = lsim_metrics(car, road, t)
    for i, c in enumerate(ACC):
        assert float(m.rms[c]) == pytest.approx(rms[i], rel=1e-10), c
        assert float(m.peak[c]) == pytest.approx(peak[i], rel=1e-10), c
