"""Frequency-domain response: transfer functions, stationary r.m.s. on ISO 8608 roads, gradients."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import (
    central_difference,
    frequency_response_reference,
    stationary_rms_reference,
    track_response_reference,
)

import ride_jax as rj
from ride_jax._comfort.weighting import weighting
from ride_jax._model.assembly import layout
from ride_jax._response import frequency as F
from ride_jax._road.roads import iso8608_road, track_coherence

_zeta_min = jax.jit(lambda v: jnp.min(rj.modes(v).damping_ratio))


def _random_designs(n, seed, zeta_min=0.02):
    """Seeded random designs (fields 0.4-2.5x the paper's) whose damping ratios are >= zeta_min."""
    rng = np.random.default_rng(seed)
    base = rj.paper_vehicle()
    out = []
    while len(out) < n:
        ch = {}
        for name in (
            "k_susp c_susp k_tyre k_seat c_seat k_body c_body k_head c_head m_sprung I_roll "
            "I_pitch m_unsprung m_seat m_body m_head"
        ).split():
            val = np.asarray(getattr(base, name))
            ch[name] = val * np.exp(rng.uniform(np.log(0.4), np.log(2.5), val.shape))
        ch.update(
            l_front=rng.uniform(0.9, 1.6),
            l_rear=rng.uniform(0.9, 1.6),
            x_seat=rng.uniform(-0.5, 0.5),
            y_seat=rng.uniform(-0.4, 0.4),
            k_arb_front=rng.uniform(0, 2e4),
            c_tyre=rng.uniform(0, 100),
        )
        v = base.replace(**ch)
        if float(_zeta_min(v)) >= zeta_min:
            out.append(v)
    return out


def _numpy_response(vehicle, freq_hz):
    """Reference (n_f, n_channels, 4): the numpy model of tests/helpers, all channels."""
    return frequency_response_reference(vehicle, np.atleast_1d(freq_hz))


def _numpy_rms(vehicle, road, speed, channels, weightings, n=20000):
    """Reference r.m.s. on a dense log grid (tests/helpers), the coherency from ride_jax._road.roads
    (tested against its formula in test_roads)."""
    return stationary_rms_reference(
        vehicle,
        road,
        speed,
        channels,
        weightings,
        n=n,
        coherence=lambda nsp: np.asarray(track_coherence(road, nsp)),
    )


CH = ("seat_acc", "head_acc", "susp_defl_1", "susp_defl_3", "tyre_force_1", "tyre_force_4")
WT = ("Wk", "Wk", None, None, None, None)


# One channel of each kind (accelerations, rotations, displacements, deflection, tyre force).
_FR_CHANNELS = (
    "head_acc",
    "seat_acc",
    "pitch",
    "roll",
    "z_body",
    "z_wheel_3",
    "wheel_acc_2",
    "susp_defl_4",
    "tyre_force_1",
    "pitch_acc",
    "floor_acc",  # -w^2 times the seat attachment point's displacement (not its state row)
    "seat_acc_x",
)


def test_frequency_response_matches_state_space_solve():
    # The paper's car, and one with every structural term the paper lacks (anti-roll bars, tyre
    # damping, per-corner values, seat off-centre).
    other = rj.paper_vehicle().replace(
        k_arb_front=8000.0,
        k_arb_rear=3000.0,
        c_tyre=80.0,
        k_susp=[14000.0, 16000.0, 19000.0, 21000.0],
        c_susp=[900.0, 1000.0, 1100.0, 1300.0],
        x_seat=-0.2,
        y_seat=0.3,
    )
    for v in [rj.paper_vehicle(), other]:
        f = np.array([0.0, 0.3, 0.8, 1.5, 9.14, 20.0, 150.0])
        h = np.asarray(F.frequency_response(v, f, channels=_FR_CHANNELS))
        ref = _numpy_response(v, f)[:, [rj.CHANNELS.index(c) for c in _FR_CHANNELS]]
        np.testing.assert_allclose(h, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


def test_static_transmissibility_is_one():
    # At f -> 0 the whole car follows the road: wheels and bounce move 1:1, no pitch or roll.
    g = np.asarray(
        F.transmissibility(
            rj.paper_vehicle(),
            np.array([1e-5]),
            speed=22.2,
            channels=("z_wheel_1", "z_wheel_3", "bounce", "z_seat", "z_head"),
        )
    )
    np.testing.assert_allclose(g[0], 1.0, rtol=1e-6)


def test_track_response_combines_wheels_with_delay():
    v = rj.paper_vehicle()
    f = np.array([0.5, 2.0, 7.0])
    speed = 15.0
    h = np.asarray(F.frequency_response(v, f, channels=("seat_acc", "roll")))
    t = np.asarray(
        F.track_response(v, f, speed=speed, channels=("seat_acc", "roll"), tracks="coherent")
    )
    e = np.exp(-2j * np.pi * f * float(v.wheelbase) / speed)[:, None]
    np.testing.assert_allclose(t[..., 0], h[..., 0] + e * h[..., 3], rtol=1e-12)
    np.testing.assert_allclose(t[..., 1], h[..., 1] + e * h[..., 2], rtol=1e-12)


@pytest.mark.parametrize("tracks", ["identical", "independent", "coherent"])
def test_stationary_rms_matches_dense_reference(tracks):
    road = iso8608_road("C", tracks=tracks)
    designs = [rj.paper_vehicle(), *_random_designs(3, seed={"identical": 1}.get(tracks, 2))]
    speeds = [22.2, 6.0, 35.0, 14.0]
    for v, speed in zip(designs, speeds, strict=True):
        ours = np.asarray(F.stationary_rms(v, road, speed=speed, channels=CH, weightings=WT))
        ref = _numpy_rms(v, road, speed, CH, WT)
        np.testing.assert_allclose(ours, ref, rtol=5e-3)


def test_dense_solver_matches_the_reference_and_the_sparse_solver():
    # The optimiser's L-BFGS solver (ride_jax._design.optimise.SOLVER): LAPACK's LU per frequency,
    # not
    # the unrolled elimination. Same quadrature, so the same reference accuracy; the solves
    # themselves agree to round-off; its forward-mode Jacobian (what the optimiser takes)
    # matches central differences.
    road = iso8608_road("C", tracks="coherent")
    v = _random_designs(1, seed=3)[0]
    rms = {
        s: np.asarray(F.stationary_rms(v, road, speed=14.0, channels=CH, weightings=WT, solver=s))
        for s in F.SOLVERS
    }
    np.testing.assert_allclose(rms["dense"], _numpy_rms(v, road, 14.0, CH, WT), rtol=5e-3)
    np.testing.assert_allclose(rms["dense"], rms["sparse"], rtol=1e-11)
    # The PSD too (the seat PSD figure takes the dense solve, REPORT_SOLVER).
    f = np.array([0.5, 1.2, 4.0, 9.5])
    psd = {
        s: np.asarray(
            F.stationary_psd(v, road, f, speed=14.0, channels=CH, weightings=WT, solver=s)
        )
        for s in F.SOLVERS
    }
    np.testing.assert_allclose(psd["dense"], psd["sparse"], rtol=1e-11)

    def metrics(k):
        m = F.ride_metrics(v.replace(k_susp=k), road, speed=14.0, solver="dense")
        return jnp.concatenate([jnp.stack([m.seat_aw, m.head_aw]), m.tyre_force_rms])

    k = np.asarray(v.k_susp, dtype=float)
    jac = np.asarray(jax.jacfwd(metrics)(jnp.asarray(k)))
    for i in range(k.size):
        corner = lambda ki, i=i: np.asarray(metrics(np.where(np.arange(4) == i, ki, k)))  # noqa: E731
        fd = central_difference(corner, k[i], scale=10 * k[i])
        np.testing.assert_allclose(jac[:, i], fd, rtol=1e-5, atol=1e-9 * np.max(np.abs(fd)))
    with pytest.raises(ValueError, match="solver must be one of sparse, dense, got 'lu'"):
        F.ride_metrics(v, road, speed=14.0, solver="lu")
    with pytest.raises(ValueError, match="solver must be one of sparse, dense, got 'lu'"):
        F.stationary_psd(v, road, f, speed=14.0, channels=CH, solver="lu")


def _with_lightest_damping(v, zeta):
    """``v`` with every damper scaled so that its lightest mode has damping ratio ``zeta``."""
    names = "c_susp c_seat c_body c_head c_tyre".split()
    for _ in range(3):  # the lightest mode's ratio is nearly, not exactly, linear in the scale
        scale = zeta / float(_zeta_min(v))
        v = v.replace(**{n: np.asarray(getattr(v, n)) * scale for n in names})
    return v


@pytest.mark.parametrize(
    ("zeta", "tracks", "speed", "seed"),
    [(0.002, "identical", 33.5, 7), (0.003, "independent", 8.0, 8), (0.01, "coherent", 20.0, 9)],
)
def test_lightly_damped_designs_within_half_percent(zeta, tracks, speed, seed):
    # Issue 13 section 5: the panels follow each mode's half-power width, so a lightly damped
    # design is as accurate as a well damped one (the old fixed-width grid was -5.8 % here).
    road = iso8608_road("B", tracks=tracks)
    v = _with_lightest_damping(_random_designs(1, seed=seed)[0], zeta)
    np.testing.assert_allclose(float(_zeta_min(v)), zeta, rtol=1e-3)
    ch = (*CH, "susp_defl_2", "susp_defl_4", "tyre_force_2", "tyre_force_3")
    wt = (*WT, None, None, None, None)
    ours = np.asarray(F.stationary_rms(v, road, speed=speed, channels=ch, weightings=wt))
    # A dense reference: 150 000 nodes put ~25 nodes within the narrowest half-power band.
    ref = _numpy_rms(v, road, speed, ch, wt, n=150000)
    np.testing.assert_allclose(ours, ref, rtol=5e-3)


def test_undamped_design_is_infinite_and_says_why():
    # No damper at all: every resonance is unbounded on a random road. The old grid returned a
    # finite seat a_w (136 m/s^2) that grew with the number of nodes.
    v = rj.paper_vehicle().replace(c_susp=0.0, c_seat=0.0, c_body=0.0, c_head=0.0, c_tyre=0.0)
    road = iso8608_road("C")
    rms = np.asarray(F.stationary_rms(v, road, speed=20.0, channels=CH, weightings=WT))
    assert np.all(np.isposinf(rms)), rms
    m = F.ride_metrics(v, road, speed=20.0)
    assert np.isposinf(float(m.seat_aw)) and np.all(np.isposinf(np.asarray(m.susp_defl_rms)))
    why = rj.stationary_status(v)
    assert why is not None and "no damping" in why and "\n" not in why
    assert rj.stationary_status(rj.paper_vehicle()) is None


def test_unstable_poles_give_nan():
    # Negative damping puts poles in the right half plane: no stationary response exists.
    road = iso8608_road("C")

    @jax.jit
    def seat(c_seat):  # traced, so no constructor check: the value itself must say so
        v = rj.paper_vehicle().replace(c_seat=c_seat)
        return F.stationary_rms(v, road, speed=20.0, channels=("seat_acc",), weightings="Wk")[0]

    assert np.isnan(float(seat(-300.0)))
    assert np.isfinite(float(seat(300.0)))


def test_coherence_limits():
    v = rj.paper_vehicle()
    ch = ("roll", "susp_defl_2")

    def rms(tracks, n_coh=0.2):
        road = rj.ISO8608Road(tracks=tracks, n_coherence=n_coh)
        return np.asarray(F.stationary_rms(v, road, speed=20.0, channels=ch))

    np.testing.assert_allclose(rms("coherent", 1e9), rms("identical"), rtol=1e-6)
    np.testing.assert_allclose(rms("coherent", 1e-9), rms("independent"), rtol=1e-6)


def _seat_aw(veh):
    road = iso8608_road("C")
    return F.stationary_rms(veh, road, speed=22.2, channels=("seat_acc",), weightings="Wk")[0]


def test_gradient_matches_finite_differences():
    v = rj.paper_vehicle()
    grad = jax.grad(_seat_aw)(v)
    for name in ("k_susp", "c_susp", "k_seat", "c_seat"):
        x0 = np.asarray(getattr(v, name), dtype=float)
        g = np.atleast_1d(np.asarray(getattr(grad, name)))
        for i in range(x0.size):
            step = np.zeros_like(x0).ravel()
            step[i] = np.sqrt(np.finfo(float).eps) * x0.ravel()[i] * 10
            step = step.reshape(x0.shape)
            fd = _seat_aw(v.replace(**{name: x0 + step})) - _seat_aw(v.replace(**{name: x0 - step}))
            fd = fd / (2 * step.ravel()[i])
            np.testing.assert_allclose(g[i], float(fd), rtol=1e-5, err_msg=f"{name}[{i}]")


def test_symmetric_car_gradient_is_finite():
    # Seat on the CG, equal axle distances: the wheel modes are as close as they get, and the
    # pitch- and roll-type wheel modes of a symmetric car do not mix.
    v = rj.paper_vehicle().replace(x_seat=0.0, y_seat=0.0, l_front=1.25, l_rear=1.25)
    grad = jax.grad(_seat_aw)(v)
    for leaf in jax.tree.leaves(grad):
        assert np.all(np.isfinite(np.asarray(leaf)))
    assert float(np.abs(np.asarray(grad.k_seat))) > 0


def test_vmap_matches_loop_and_compiles_once():
    road = iso8608_road("D")
    designs = _random_designs(3, seed=11)
    batch = jax.tree.map(lambda *x: jnp.stack(x), *designs)
    speeds = jnp.array([10.0, 20.0, 30.0])

    def one(v, s):
        return F.stationary_rms(v, road, speed=s, channels=CH, weightings=WT)

    batched = np.asarray(jax.vmap(one)(batch, speeds))
    F._stationary_rms_jit.clear_cache()
    loop = np.array([np.asarray(one(v, s)) for v, s in zip(designs, speeds, strict=True)])
    assert F._stationary_rms_jit._cache_size() == 1
    np.testing.assert_allclose(batched, loop, rtol=1e-12)


def test_ride_metrics_consistent_with_stationary_rms():
    v = rj.paper_vehicle()
    road = iso8608_road("C")
    m = F.ride_metrics(v, road, speed=22.2)
    rms = np.asarray(
        F.stationary_rms(
            v,
            road,
            speed=22.2,
            channels=("seat_acc", "head_acc", "susp_defl_2", "tyre_force_3"),
            weightings=("Wk", "Wk", None, None),
        )
    )
    np.testing.assert_allclose(
        [m.seat_aw, m.head_aw, m.susp_defl_rms[1], m.tyre_force_rms[2]], rms, rtol=1e-12
    )
    # Static tyre loads carry the whole weight.
    total = sum(float(getattr(v, n)) for n in ("m_sprung", "m_seat", "m_body", "m_head"))
    total += float(np.sum(v.m_unsprung))
    np.testing.assert_allclose(float(np.sum(m.static_tyre_load)), total * rj.GRAVITY, rtol=1e-10)
    np.testing.assert_allclose(m.tyre_load_ratio, m.tyre_force_rms / m.static_tyre_load)


def test_bad_input():
    v = rj.paper_vehicle()
    road = iso8608_road("C")
    with pytest.raises(ValueError, match="unknown weighting"):
        F.stationary_rms(v, road, speed=20.0, channels=("seat_acc",), weightings=("Wz",))
    with pytest.raises(ValueError, match="unknown channel"):
        F.stationary_rms(v, road, speed=20.0, channels=("seat",))
    with pytest.raises(ValueError, match="speed"):
        F.stationary_rms(v, road, speed=-1.0, channels=("seat_acc",))
    with pytest.raises(ValueError, match="freq_hz"):
        F.frequency_response(v, np.array([1.0, -2.0]))
    with pytest.raises(ValueError, match="freq_hz"):
        F.frequency_response(v, np.array([np.nan]))
    with pytest.raises(ValueError, match="ISO8608Road"):
        F.stationary_rms(v, rj.SineRoad(), speed=20.0, channels=("seat_acc",))
    with pytest.raises(ValueError, match="road class"):
        iso8608_road("Z")


def test_stationary_rms_agrees_with_long_time_domain_simulation():
    # One run over exactly one period of a generated class C road (identical tracks) at 10 m/s,
    # the first 5 s dropped. A seeded road is one periodic profile with exact line amplitudes
    # (ride_jax._road.wheel_inputs), so the mean square over a period is the stationary integral as
    # a
    # sum over the lattice lines (dn = 3e-4 cycles/m): no realisation scatter, only that sum's
    # quadrature error and the decaying start transient. (Runs shorter than a period scatter by
    # ~5 % in r.m.s., as a real road does.)
    v = rj.paper_vehicle()
    road = iso8608_road("C")
    ch = ("seat_acc", "head_acc", "susp_defl_1", "susp_defl_3", "bounce", "pitch")
    wt = ("Wk", "Wk", None, None, None, None)
    dt = 0.004  # the band reaches n_max v = 100 Hz < Nyquist
    from ride_jax._road.wheel_inputs import profile_grid

    grid = profile_grid(road)
    period_s = grid.n_points * grid.dx / 10.0  # 327.68 s
    r = rj.simulate(v, road, speed=10.0, duration=5.0 + period_s, dt=dt, key=jax.random.key(0),
                    channels=ch)  # fmt: skip
    t = np.asarray(r.t)
    keep = (t >= 5.0 - dt / 2) & (t < 5.0 + period_s - dt / 2)
    assert keep.sum() == round(period_s / dt)
    rms = []
    for c, w in zip(ch, wt, strict=True):
        x = np.asarray(r[c])
        x = rj.weight_signal(x, dt, w) if w else x
        rms.append(np.sqrt(np.mean(x[keep] ** 2)))
    ours = np.asarray(F.stationary_rms(v, road, speed=10.0, channels=ch, weightings=wt))
    np.testing.assert_allclose(rms, ours, rtol=0.005)  # measured: 0.18 % (seat, Wk filter)


def test_table5_against_numpy_and_the_paper():
    rows = rj.table5()
    v = rj.paper_vehicle()
    h = _numpy_response(v, np.array([0.8]))[0]  # (channels, 4)
    e = np.exp(-2j * np.pi * 0.8 * float(v.wheelbase) / (80 / 3.6))
    for r in rows:
        c = rj.CHANNELS.index(r["channel"])
        ref = abs(h[c, 0] + h[c, 1] + e * (h[c, 2] + h[c, 3])) * 1.0  # mm per 1 mm of road
        np.testing.assert_allclose(r["amplitude_mm"], ref, rtol=1e-10)
        # The paper reads its amplitudes off transient plots (NOTES.md): ~10 % at best.
        assert abs(r["rel_diff_matlab"]) < 0.07, r


def test_stationary_psd_matches_the_reference_integrand():
    """stationary_psd is the integrand of stationary_rms: |W|^2 G(f) |a + b|^2 (identical)."""
    v = rj.paper_vehicle().replace(c_tyre=50.0)
    road = iso8608_road("D")
    speed = 15.0
    f = np.array([0.5, 1.0, 1.6, 4.0, 9.1, 30.0])
    ch = ("seat_acc", "pitch", "tyre_force_2")
    ours = np.asarray(rj.stationary_psd(v, road, f, speed=speed, channels=ch, weightings="Wk"))
    h = track_response_reference(v, f, speed, ch)
    g = 1024e-6 * (f / speed / 0.1) ** -2.0 / speed
    w2 = np.asarray(weighting("Wk", f)) ** 2
    ref = g[:, None] * w2[:, None] * np.abs(h[..., 0] + h[..., 1]) ** 2
    np.testing.assert_allclose(ours, ref, rtol=1e-10)
    # Unweighted, and a Model in place of the Vehicle.
    plain = rj.stationary_psd(rj.assemble(v), road, f, speed=speed, channels=ch)
    np.testing.assert_allclose(plain, ref / w2[:, None], rtol=1e-10)


def test_plot_transmissibility_and_seat_psd_draw_the_reference_curves():
    """The figures' lines hold the response (not only a file): checked against tests/helpers."""
    v = rj.paper_vehicle()
    speed = 80 / 3.6
    fig = rj.plot_transmissibility(v, speed=speed, channels=("bounce", "z_wheel_3"))
    lines = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) > 2]
    assert [ln.get_label() for ln in lines] == ["sprung-mass bounce", "wheel 3 (rear right)"]
    f = np.asarray(lines[0].get_xdata())
    h = track_response_reference(v, f, speed, ("bounce", "z_wheel_3"))
    ref = np.abs(h[..., 0] + h[..., 1])
    for j, ln in enumerate(lines):
        np.testing.assert_allclose(ln.get_ydata(), ref[:, j], rtol=1e-9)
    road = iso8608_road("C")
    fig = rj.plot_seat_psd(v, road, speed=speed)
    raw, wk = fig.axes[0].get_lines()[:2]
    f = np.asarray(wk.get_xdata())
    h = track_response_reference(v, f, speed, ("seat_acc",))[:, 0]
    g = 256e-6 * (f / speed / 0.1) ** -2.0 / speed
    psd = g * np.abs(h[:, 0] + h[:, 1]) ** 2
    np.testing.assert_allclose(raw.get_ydata(), psd, rtol=1e-9)
    np.testing.assert_allclose(wk.get_ydata(), psd * np.asarray(weighting("Wk", f)) ** 2, rtol=1e-9)
    (dotted,) = fig.axes[1].get_lines()  # |Wk| on the right axis, from the figure's one program
    np.testing.assert_allclose(dotted.get_ydata(), np.asarray(weighting("Wk", f)), rtol=1e-12)
    a_w = _numpy_rms(v, road, speed, ("seat_acc",), ("Wk",))[0]
    # The label rounds to 3 decimals: it must be the reference to within that rounding (plus the
    # quadrature's accuracy), not the same digits (the reference may sit on a rounding edge).
    shown = float(re.search(r"a_w = ([0-9.]+)", wk.get_label()).group(1))
    assert abs(shown - a_w) <= 5e-4 + 1e-3 * a_w, (shown, a_w)
    with pytest.raises(ValueError, match="vehicles must hold at least one design"):
        rj.plot_seat_psd({}, road, speed=speed)


def test_the_psd_figures_program_is_traced_once_per_machine(watch_exported_calls):
    """plot_seat_psd's curves (F.psd_curves): with the cache on, one exported program for a
    concrete design; its PSDs against the numpy reference response, its a_w against the dense
    numpy integral, its |Wk| against weighting()."""
    from pathlib import Path

    calls = watch_exported_calls()
    v, road, speed = rj.paper_vehicle(), iso8608_road("C", tracks="independent"), 20.0
    f = np.geomspace(0.5, 40.0, 9)
    raw, wk, a_w, w_k = F.psd_curves(v, road, f, speed=speed, channel="head_acc")
    assert calls == [("psd_curves", True)]
    assert list(Path(jax.config.jax_compilation_cache_dir, "exported").glob("*.jax"))
    h = track_response_reference(v, f, speed, ("head_acc",))[:, 0]
    g = 256e-6 * (f / speed / 0.1) ** -2.0 / speed
    psd = g * (np.abs(h[:, 0]) ** 2 + np.abs(h[:, 1]) ** 2)  # independent tracks
    np.testing.assert_allclose(raw, psd, rtol=1e-9)
    np.testing.assert_allclose(wk, psd * np.asarray(weighting("Wk", f)) ** 2, rtol=1e-9)
    np.testing.assert_allclose(w_k, np.asarray(weighting("Wk", f)), rtol=1e-12)
    # GRID's validated worst error is 0.21 % (module docstring), on far lighter damping.
    reference = _numpy_rms(v, road, speed, ("head_acc",), ("Wk",))[0]
    assert float(a_w) == pytest.approx(reference, rel=2.5e-3)


def test_ride_metrics_assembles_the_model_once(monkeypatch):
    from ride_jax import _programs
    from ride_jax._model import assembly as _model

    F._patterns(layout(rj.paper_vehicle()))  # cached once per process; warm it first
    # The assembly is a jitted program of its own, called through ride_jax._programs (its trace
    # may be cached by an earlier test, so the count is of calls, not of traces).
    calls = []
    real = _programs.call

    def call(jitted, *args, **kwargs):
        calls.append(jitted is _model._assemble)
        return real(jitted, *args, **kwargs)

    monkeypatch.setattr(_programs, "call", call)
    grid = F.Grid(n_base=15)  # a grid no other test uses, so this call traces afresh
    m = rj.ride_metrics(rj.paper_vehicle(), iso8608_road("C"), speed=20.0, grid=grid)
    assert sum(calls) == 1
    assert np.isfinite(float(m.seat_aw))


def test_solve_second_derivatives_match_the_dense_closed_form():
    # x(s) = Z(s)^-1 r with Z(s) = K - w^2 M + j w s C: x' = -Z^-1 (j w C) x and
    # x'' = -2 Z^-1 (j w C) x' (Z'' = 0), by numpy's dense solve. Forward over forward and
    # reverse over reverse differentiate the sparse solve's derivative rule, whose Z v
    # (ride_jax._response.frequency._matvec) only second derivatives use.
    M, C, K, K_road, C_road = (np.asarray(a) for a in rj.matrices(rj.paper_vehicle()))
    omega = 2 * np.pi * np.array([0.7, 1.3, 4.0, 11.0])
    lay = layout(rj.paper_vehicle())
    pairs = sorted(F._patterns(lay)[0])
    r = (K_road + 1j * omega[:, None, None] * C_road)[:, :, 0]  # (n_f, 10): wheel 1 moves

    def solve(s):
        z = {(i, j): K[i, j] - omega**2 * M[i, j] + 1j * omega * s * C[i, j] for i, j in pairs}
        z = {p: jnp.asarray(v) for p, v in z.items()}
        rhs = {i: jnp.asarray(r[None, :, i]) for i in range(10) if np.any(r[:, i])}  # (1, n_f)
        x = F._ldl_solve(lay, z, rhs)
        return jnp.stack([x[i][0] for i in range(10)], axis=-1)

    d2 = jax.jacfwd(jax.jacfwd(solve))(1.0)
    e2 = jax.grad(jax.grad(lambda s: jnp.sum(jnp.abs(solve(s)) ** 2)))(1.0)
    z = K[None] - omega[:, None, None] ** 2 * M[None] + 1j * omega[:, None, None] * C[None]
    dz = 1j * omega[:, None, None] * C[None]
    x = np.linalg.solve(z, r[..., None])
    x1 = -np.linalg.solve(z, dz @ x)
    x2 = -2 * np.linalg.solve(z, dz @ x1)
    np.testing.assert_allclose(
        np.asarray(d2), x2[..., 0], rtol=1e-10, atol=1e-10 * np.abs(x2).max()
    )
    # d^2/ds^2 sum |x|^2 = 2 sum (|x'|^2 + Re(conj(x) x''))
    np.testing.assert_allclose(
        float(e2), np.sum(2 * (np.abs(x1) ** 2 + (np.conj(x) * x2).real)), rtol=1e-10
    )


# --- two tracks: one factorisation, the coherence interpolated across the band (issue 41) ------


def _isotropic_coherence_scipy(n, track_width, waviness):
    """Dodds & Robson's coherency 2^(1 - nu) / Gamma(nu) a^nu K_nu(a), a = 2 pi n B, nu = w / 2,
    by scipy's Bessel function."""
    from scipy.special import gamma, kv

    nu = waviness / 2.0
    a = 2 * np.pi * np.asarray(n) * track_width
    return 2 ** (1 - nu) / gamma(nu) * a**nu * kv(nu, a)


@pytest.mark.parametrize(
    "tracks, track_width, waviness", [("isotropic", 1.5, 2.0), ("coherent", None, 2.0)]
)
def test_two_track_rms_matches_numpy_response_on_the_same_nodes(tracks, track_width, waviness):
    # The same quadrature nodes and weights (quadrature_grid) with the numpy model's responses to
    # the left and right tracks (a dense solve per frequency, tests/helpers) and the coherency from
    # scipy's K_nu: only round-off and the coherence interpolant differ.
    road = rj.ISO8608Road(tracks=tracks, track_width=track_width, waviness=waviness)
    designs = [rj.paper_vehicle(), *_random_designs(2, seed=7)]
    for v, speed in zip(designs, [22.2, 8.0, 31.0], strict=True):
        ours = np.asarray(F.stationary_rms(v, road, speed=speed, channels=CH, weightings=WT))
        f, w = (np.asarray(a) for a in F.quadrature_grid(v, road, speed))
        h = track_response_reference(v, f, speed, CH)
        n = f / speed
        if tracks == "isotropic":
            gam = _isotropic_coherence_scipy(n, track_width, waviness)
        else:
            gam = np.exp(-n / float(road.n_coherence))
        a, b = h[..., 0], h[..., 1]
        s = np.abs(a) ** 2 + np.abs(b) ** 2 + 2 * gam[:, None] * np.real(a * np.conj(b))
        g = float(road.gd_n0) * (n / 0.1) ** (-waviness) / speed
        w2 = np.stack(
            [np.ones_like(f) if wt is None else np.asarray(weighting(wt, f)) ** 2 for wt in WT], 1
        )
        ref = np.sqrt(np.sum(w[:, None] * g[:, None] * s * w2, axis=0))
        np.testing.assert_allclose(ours, ref, rtol=1e-10)


class _KinkedRoad:
    """A stationary road's band and a coherence with a kink (not smooth: no interpolant)."""

    n_min, n_max = 0.01, 10.0

    def coherence(self, n, *, track_width=None):
        return jnp.maximum(0.0, 1.0 - jnp.asarray(n) / 0.3)


def test_band_coherence_matches_scipy_and_falls_back_where_not_smooth():
    n = np.exp(np.random.default_rng(3).uniform(np.log(0.01), np.log(10.0), 3000))
    for width, waviness in ((1.0, 2.0), (2.0, 2.0), (1.5, 3.0), (1.2, 1.4)):
        road = rj.ISO8608Road(tracks="isotropic", track_width=width, waviness=waviness)
        ours = np.asarray(F._band_coherence(road, jnp.asarray(n), None))
        ref = _isotropic_coherence_scipy(n, width, waviness)
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-13, err_msg=f"{width}, {waviness}")
    road = rj.ISO8608Road(tracks="coherent", n_coherence=0.2)
    ours = np.asarray(F._band_coherence(road, jnp.asarray(n), None))
    np.testing.assert_allclose(ours, np.exp(-n / 0.2), rtol=0, atol=1e-13)
    road = rj.ISO8608Road(tracks="independent")
    np.testing.assert_array_equal(np.asarray(F._band_coherence(road, jnp.asarray(n), None)), 0.0)
    # A wide band (the series' degree too low) and a kinked coherence: the exact values.
    wide = rj.ISO8608Road(tracks="isotropic", track_width=2.0, n_min=1e-4, n_max=100.0)
    m = np.exp(np.linspace(np.log(1e-4), np.log(100.0), 500))
    ours = np.asarray(F._band_coherence(wide, jnp.asarray(m), None))
    np.testing.assert_allclose(ours, _isotropic_coherence_scipy(m, 2.0, 2.0), rtol=0, atol=1e-13)
    kinked = _KinkedRoad()
    ours = np.asarray(F._band_coherence(kinked, jnp.asarray(n), None))
    # (an interpolant of the kink would be off by 1e-4 near it)
    np.testing.assert_allclose(ours, np.maximum(0.0, 1.0 - n / 0.3), rtol=1e-12, atol=0)


def test_isotropic_gradient_matches_finite_differences():
    # Reverse and forward mode through the two-track solve and the interpolated coherence,
    # against central differences (step sqrt(eps) x the value).
    road = rj.ISO8608Road(tracks="isotropic", track_width=1.5)
    v = rj.paper_vehicle()
    channels = ("seat_acc", "head_acc")

    def aw(x):  # x = (k_susp, c_seat, speed)
        veh = v.replace(k_susp=jnp.full(4, x[0]), c_seat=x[1])
        return F.stationary_rms(veh, road, speed=x[2], channels=channels, weightings="Wk")

    x0 = np.array([float(v.k_susp[0]), float(v.c_seat), 18.0])
    jac_rev = np.asarray(jax.jacrev(aw)(jnp.asarray(x0)))  # (channel, parameter)
    jac_fwd = np.asarray(jax.jacfwd(aw)(jnp.asarray(x0)))
    np.testing.assert_allclose(jac_fwd, jac_rev, rtol=1e-12)
    for j in range(3):
        unit = np.eye(3)[j]
        fd = central_difference(lambda t, u=unit: np.asarray(aw(jnp.asarray(x0 + t * u))), 0.0,
                                scale=x0[j])  # fmt: skip
        np.testing.assert_allclose(jac_rev[:, j], fd, rtol=1e-6, err_msg=f"parameter {j}")
