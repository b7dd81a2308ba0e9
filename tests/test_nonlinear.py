"""Nonlinear elements: stops, tyre lift-off, damper tables, semi-active damping (issue 15).

References: the exact linear simulation (ride_jax.simulate of the linear vehicle), scipy's
solve_ivp (Radau, rtol 1e-9, exact Jacobian) of the equations written out below from the element
physics, numpy recomputations of the design metrics from the histories, and central finite
differences for gradients.
"""

import json
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ride_jax as rj
from ride_jax._app.cli import main
from ride_jax._design.columns import metric_columns

SPEED = 30 / 3.6  # m/s
BUMP = rj.EventRoad(height=0.06, length=0.5, position=1.0)
TABLE_V = [-1.0, -0.3, 0.0, 0.3, 1.0]  # m/s, rebound +
TABLE_F = [-500.0, -200.0, 0.0, 600.0, 1200.0]  # N, asymmetric and digressive
REAR_F = [-400.0, -180.0, 0.0, 500.0, 900.0]


def _nonlinear_vehicle(**changes):
    v = rj.paper_vehicle().replace(
        bump_stop_gap=0.02,
        bump_stop_k=150000.0,
        rebound_stop_gap=0.03,
        rebound_stop_k=150000.0,
        tyre_lift_off=True,
        damper_front_velocity=TABLE_V,
        damper_front_force=TABLE_F,
        damper_rear_velocity=TABLE_V,
        damper_rear_force=REAR_F,
    )
    return v.replace(**changes) if changes else v


# --- the exact linear path ----------------------------------------------------------------------


def test_linear_elements_reproduce_exact_linear_simulation():
    """Tables equal to c_susp and infinite gaps: the nonlinear solver equals the exact one."""
    v = rj.paper_vehicle().replace(c_susp=[900.0, 900.0, 700.0, 700.0], c_tyre=80.0)
    dt, duration = 1e-3, 0.8  # both axles cross the bump (front 0.12 s, rear 0.42 s)
    ref = rj.simulate(v, BUMP, speed=SPEED, duration=duration, dt=dt)
    nl = v.replace(
        bump_stop_gap=np.inf,
        bump_stop_k=150000.0,
        rebound_stop_gap=np.inf,
        rebound_stop_k=150000.0,
        damper_front_velocity=[-1.0, 0.0, 2.0],
        damper_front_force=[-900.0, 0.0, 1800.0],
        damper_rear_velocity=[-1.0, 1.0],
        damper_rear_force=[-700.0, 700.0],
    )
    got = rj.simulate(nl, BUMP, speed=SPEED, duration=duration, dt=dt, channels=rj.CHANNELS)
    assert isinstance(got, rj.Response)
    for c in rj.CHANNELS:
        a, b = np.asarray(ref[c]), np.asarray(got[c])
        assert np.max(np.abs(a - b)) <= 1e-6 * np.max(np.abs(a)), c


def test_linear_vehicle_unchanged():
    """No nonlinear field set: the vehicle's PyTree and the linear path are exactly today's."""
    v = rj.paper_vehicle()
    assert len(jax.tree.leaves(v)) == len(rj.FIELD_NAMES)
    assert "bump_stop_gap" not in v.to_dict()


# --- against scipy Radau of the same physics, written out here ---------------------------------


def _reference(v, dt, duration):
    """solve_ivp(Radau) of the 10-DOF model with stops, lift-off and damper tables."""
    mats = rj.matrices(v.replace(c_susp=0.0))  # linear part without the suspension dampers
    M = np.diag(np.asarray(mats.M))
    K = np.array(mats.K)
    K_road = np.array(mats.K_road)
    C = np.array(mats.C)
    k_t = np.asarray(v.k_tyre)
    for i in range(4):  # take the tyres out: they are applied below, with lift-off
        K[6 + i, 6 + i] -= k_t[i]
        K_road[6 + i, i] -= k_t[i]
    assert np.allclose(K_road, 0.0)
    static = np.asarray(rj.static_equilibrium(v).tyre_load)
    # Suspension extension of corner i: bounce + x_i pitch + y_i roll - wheel_i (paper frame:
    # x rearward, y right; corners FL, FR, RR, RL).
    lf, lr, b = float(v.l_front), float(v.l_rear), 0.5
    xs, ys = [-lf, -lf, lr, lr], [-b, b, b, -b]
    S = np.zeros((4, 10))
    for i in range(4):
        S[i, 3], S[i, 4], S[i, 5], S[i, 6 + i] = 1.0, xs[i], ys[i], -1.0
    tables = [(TABLE_V, TABLE_F)] * 2 + [(TABLE_V, REAR_F)] * 2

    def table(vt, ft, x):
        vt, ft = np.asarray(vt), np.asarray(ft)
        if x < vt[0]:
            return ft[0] + (x - vt[0]) * (ft[1] - ft[0]) / (vt[1] - vt[0])
        if x > vt[-1]:
            return ft[-1] + (x - vt[-1]) * (ft[-1] - ft[-2]) / (vt[-1] - vt[-2])
        return np.interp(x, vt, ft)

    def road(t):  # half-sine bump under the front wheels, the rear one wheelbase later
        out = np.zeros(4)
        for i, delay in enumerate([0.0, 0.0, lf + lr, lf + lr]):
            s = SPEED * t - BUMP.position - delay
            if 0.0 <= s <= BUMP.length:
                out[i] = BUMP.height * np.sin(np.pi * s / BUMP.length)
        return out

    def rhs(t, x):
        q, qd = x[:10], x[10:]
        u = road(t)
        f = -K @ q - C @ qd
        e, ed = S @ q, S @ qd
        for i in range(4):
            tension = table(*tables[i], ed[i])  # damper
            tension += 150000.0 * max(e[i] - 0.03, 0.0)  # rebound stop
            tension -= 150000.0 * max(-e[i] - 0.02, 0.0)  # bump stop
            f -= tension * S[i]
            tyre = max(k_t[i] * (u[i] - q[6 + i]), -static[i])  # compression +, never pulls
            f[6 + i] += tyre
        return np.concatenate([qd, f / M])

    def slope(vt, ft, x):  # d table / d velocity, the end slopes beyond the table
        vt, ft = np.asarray(vt), np.asarray(ft)
        k = int(np.clip(np.searchsorted(vt, x) - 1, 0, len(vt) - 2))
        return (ft[k + 1] - ft[k]) / (vt[k + 1] - vt[k])

    def jac(t, x):
        """The exact Jacobian of rhs on each smooth piece (Radau then needs no differencing)."""
        q, qd = x[:10], x[10:]
        u = road(t)
        e, ed = S @ q, S @ qd
        dq, dqd = -K.copy(), -C.copy()
        for i in range(4):
            dqd -= slope(*tables[i], ed[i]) * np.outer(S[i], S[i])
            contact = 150000.0 * ((e[i] > 0.03) + (-e[i] > 0.02))
            dq -= contact * np.outer(S[i], S[i])
            if k_t[i] * (u[i] - q[6 + i]) > -static[i]:  # tyre on the ground
                dq[6 + i, 6 + i] -= k_t[i]
        J = np.zeros((20, 20))
        J[:10, 10:] = np.eye(10)
        J[10:, :10] = dq / M[:, None]
        J[10:, 10:] = dqd / M[:, None]
        return J

    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    sol = solve_ivp(
        rhs,
        (0.0, t[-1]),
        np.zeros(20),
        method="Radau",
        jac=jac,
        t_eval=t,
        rtol=1e-9,  # with the exact Jacobian; 1e-6 of the 1e-3 asked of the solver
        atol=1e-11,
        max_step=2e-3,  # the road is flat at first: do not step over the bump
    )
    assert sol.success
    X = sol.y.T
    acc = np.array([rhs(tk, xk)[10:] for tk, xk in zip(t, X, strict=True)])
    U = np.array([road(tk) for tk in t])
    tyre = np.maximum(k_t * (U - X[:, 6:10]), -static)
    return {
        "seat_acc": acc[:, 2],
        **{f"susp_defl_{i + 1}": X[:, :10] @ S[i] for i in range(4)},
        **{f"tyre_force_{i + 1}": tyre[:, i] for i in range(4)},
    }


RUN = dict(speed=SPEED, duration=0.8, dt=5e-4)  # one compiled program for the tests below


@pytest.fixture(scope="module")
def bump_run():
    """A bump at 30 km/h engaging every nonlinear element: vehicle and all channels."""
    v = _nonlinear_vehicle()
    return v, rj.simulate(v, BUMP, **RUN)


def test_against_radau_bump_stops_lift_off_and_tables(bump_run):
    """Within 1e-3 of peak of scipy Radau on seat acceleration, deflection and tyre force."""
    v, got = bump_run
    # Every nonlinear element acts in this run (else the comparison would prove less).
    assert np.max(np.asarray(got["bump_stop_force_1"])) > 1000.0
    assert np.max(np.asarray(got["rebound_stop_force_3"])) > 1000.0
    assert np.mean(np.asarray(got["lift_off_1"])) > 0.005
    assert np.max(np.abs(np.asarray(got["damper_force_1"]))) > 1000.0
    ref = _reference(v, RUN["dt"], RUN["duration"])
    for c, r in ref.items():
        err = np.max(np.abs(np.asarray(got[c]) - r)) / np.max(np.abs(r))
        assert err < 1e-3, (c, err)


def test_objectives_from_the_histories(bump_run):
    """nonlinear_objectives against the histories, ride_jax.vdv and weighted_rms (numpy)."""
    v, r = bump_run
    obj = rj.nonlinear_objectives(v, BUMP, **RUN)
    assert set(obj) == set(rj.NONLINEAR_OBJECTIVE_NAMES)
    seat = np.asarray(r["seat_acc"])
    dt = RUN["dt"]
    assert float(obj["seat_vdv"]) == pytest.approx(float(rj.vdv(seat, dt)), rel=1e-6)
    assert float(obj["seat_aw"]) == pytest.approx(float(rj.weighted_rms(seat, dt)), rel=1e-6)
    assert float(obj["seat_peak_acc"]) == pytest.approx(np.max(np.abs(seat)), rel=1e-12)
    stack = lambda p: np.stack([np.asarray(r[f"{p}_{i}"]) for i in range(1, 5)])  # noqa: E731
    assert float(obj["bump_stop_force_peak"]) == pytest.approx(stack("bump_stop_force").max())
    assert float(obj["lift_off_fraction"]) == pytest.approx(stack("lift_off").mean(axis=1).max())
    assert float(obj["tyre_load_min"]) == pytest.approx(stack("tyre_load").min(), abs=1e-9)
    assert float(obj["tyre_load_min"]) >= 0.0  # lift-off: the tyre never pulls
    assert 0 < float(obj["lift_off_smooth"]) < 1


def test_plots(bump_run, tmp_path):
    v, r = bump_run
    for path in (
        rj.plot_nonlinear_events(r, tmp_path / "events.png", title="bump"),
        rj.plot_damper_curve(v, tmp_path / "damper.png"),
        rj.plot_damper_curve(
            rj.paper_vehicle().replace(semi_active="skyhook", c_sky=1e3, c_min=1e2, c_max=3e3),
            tmp_path / "semi.png",
        ),
    ):
        assert path.stat().st_size > 10_000
    partial = rj.Response(t=r.t, channels={"seat_acc": r["seat_acc"]}, road=r.road)
    with pytest.raises(ValueError, match="needs channel 'susp_defl_1'"):
        rj.plot_nonlinear_events(partial, tmp_path / "never.png")
    assert not (tmp_path / "never.png").exists()


# --- time-domain design problems and batch evaluation ---------------------------------------------

BUMP_DRIVE = rj.Condition(
    road=BUMP, speed=SPEED, duration=RUN["duration"], dt=RUN["dt"], t_start=0.0
)


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def test_time_domain_problem_against_the_histories(bump_run, tmp_path):
    """A time-domain problem on the bump: objective (seat VDV) and every constraint recomputed
    with numpy from the simulated histories; its file round-trips with the time settings."""
    v, r = bump_run
    problem = rj.DesignProblem(
        variables=(rj.Parameter("bump_stop_gap_front", 0.01, 0.04),),
        scenarios=(BUMP_DRIVE,),
        vehicle=v,
        domain="time",
        objective_kind="minimise",
        minimise="seat_vdv",
        max_bump_stop_force=2000.0,
        max_lift_off_fraction=0.01,
        max_seat_peak_acc=30.0,
    )
    f, g = problem.evaluate(v)  # the same compiled program as bump_run
    dt = RUN["dt"]
    seat = np.asarray(r["seat_acc"])
    static = np.asarray(rj.static_equilibrium(v).tyre_load)
    col = lambda p, i: np.asarray(r[f"{p}_{i}"])  # noqa: E731
    expect = {}
    for i in range(1, 5):
        expect[f"susp_defl_rms_{i}"] = np.sqrt(np.mean(col("susp_defl", i) ** 2)) / 0.02 - 1
    for i in range(1, 5):
        ratio = np.sqrt(np.mean(col("tyre_force", i) ** 2)) / static[i - 1]
        expect[f"tyre_load_ratio_{i}"] = ratio * 3 - 1
    for i in range(1, 5):
        expect[f"bump_stop_force_{i}"] = np.max(col("bump_stop_force", i)) / 2000.0 - 1
    for i in range(1, 5):
        smooth = _sigmoid(-col("tyre_load_linear", i) / (0.05 * static[i - 1]))
        expect[f"lift_off_{i}"] = np.mean(smooth) / 0.01 - 1
    expect["seat_peak_acc"] = np.max(np.abs(seat)) / 30.0 - 1
    assert problem.constraint_names == tuple(expect)
    assert float(f) == pytest.approx(float(rj.vdv(seat, dt)), rel=1e-9)
    np.testing.assert_allclose(np.asarray(g), list(expect.values()), rtol=1e-9, atol=1e-12)
    assert np.max(np.asarray(g)[8:12]) > 0  # the bump-stop limit binds on this bump

    path = tmp_path / "time.toml"
    rj.save_problem(problem, path)
    text = path.read_text()
    assert 'domain = "time"' in text and 'road = "bump:0.06:0.5"' in text
    again = rj.load_problem(path)
    assert again == problem and again.scenarios[0].dt == RUN["dt"]
    np.testing.assert_allclose(np.asarray(again.evaluate(v)[1]), np.asarray(g), rtol=1e-12)


def test_time_domain_problem_refuses_what_it_cannot_do():
    nl = _nonlinear_vehicle()
    with pytest.raises(ValueError, match="domain='time'"):  # stops would be ignored
        rj.DesignProblem(variables=(rj.Parameter("k_susp", 1e4, 6e4),), vehicle=nl)
    with pytest.raises(ValueError, match="max_bump_stop_force needs domain='time'"):
        rj.DesignProblem(variables=(rj.Parameter("k_susp", 1e4, 6e4),), max_bump_stop_force=1e3)
    with pytest.raises(ValueError, match="has no c_sky"):
        rj.DesignProblem(
            variables=(rj.Parameter("c_sky", 1e2, 1e3),), scenarios=(BUMP_DRIVE,), domain="time"
        )
    with pytest.raises(ValueError, match="bump_stop_gap"):
        rj.Parameter("bump_stop_gap", -0.01, 0.02)
    with pytest.raises(ValueError, match="ISO 8608"):
        rj.DesignProblem(variables=(rj.Parameter("k_susp", 1e4, 6e4),), scenarios=(BUMP_DRIVE,))


def test_evaluate_nonlinear_designs(bump_run):
    """evaluate on nonlinear designs: the first row is bump_run's vehicle, checked against its
    histories; a larger front gap lowers the front bump-stop force."""
    v, r = bump_run
    designs = rj.sample(["bump_stop_gap_front=0.02:0.03"], 2, method="grid", vehicle=v)
    table = rj.evaluate(
        designs,
        BUMP_DRIVE,
        metrics=("time_metrics",),  # channel metrics: simulate_metrics, tested above
        parameters=["bump_stop_gap_front"],
        progress=False,
    )
    np.testing.assert_allclose(table["bump_stop_gap_front"], [0.02, 0.03])
    seat, force = np.asarray(r["seat_acc"]), np.asarray(r["bump_stop_force_1"])
    assert table["time_seat_vdv"][0] == pytest.approx(float(rj.vdv(seat, RUN["dt"])), rel=1e-9)
    assert table["time_bump_stop_force_peak_1"][0] == pytest.approx(force.max(), rel=1e-12)
    assert metric_columns("bump_stop_force_1_peak") == ("bump_stop_force_1_peak",)
    lift = np.asarray(r["lift_off_1"])
    assert table["time_lift_off_fraction_1"][0] == pytest.approx(lift.mean(), rel=1e-12)
    assert table["time_bump_stop_force_peak_1"][1] < 0.9 * force.max()
    assert table["valid"].all()


# --- gradients ----------------------------------------------------------------------------------


def _central_difference(f, x, scale):
    h = np.sqrt(np.finfo(float).eps) * scale
    return (f(x + h) - f(x - h)) / (2 * h)


def _check_gradient(value_and_grad, p0, rel):
    grad = np.asarray(value_and_grad(p0)[1])
    for i in range(len(p0)):
        e = np.eye(len(p0))[i]
        fd = _central_difference(lambda s, e=e: float(value_and_grad(p0 + s * e)[0]), 0.0, p0[i])
        assert abs(fd) > 0
        assert grad[i] == pytest.approx(fd, rel=rel), i


def test_gradients_of_a_time_domain_problem_match_central_differences():
    """d/d(gap, stop stiffness, table force) of a time-domain problem's objective plus its
    constraints (bump-stop force, smoothed lift-off, seat VDV), through the nonlinear solver: rel
    1e-5 of central differences (step sqrt(eps) x the value). The functional is piecewise smooth in
    each parameter (contact starts and ends move with it), so it is differentiable at the point.
    """
    road = rj.EventRoad(height=0.05, length=0.5, position=0.5)
    problem = rj.DesignProblem(
        variables=(
            rj.Parameter("bump_stop_gap", 0.01, 0.04),
            rj.Parameter("rebound_stop_k", 5e4, 5e5),
        ),
        scenarios=(rj.Condition(road=road, speed=SPEED, duration=0.5, dt=2e-3, t_start=0.0),),
        vehicle=_nonlinear_vehicle(),
        domain="time",
        max_bump_stop_force=2000.0,
        max_lift_off_fraction=0.01,
        max_seat_vdv=2.0,
    )

    def objective(p):
        v = problem.vehicle_from_design(p[:2]).replace(
            damper_front_force=jnp.array(TABLE_F).at[3].set(p[2])
        )
        f, g = problem.evaluate(v)
        return f + jnp.sum(g)

    _check_gradient(jax.jit(jax.value_and_grad(objective)), np.array([0.02, 150000.0, 600.0]), 1e-5)


def test_skyhook_gain_gradient_matches_central_differences():
    """d/d c_sky of a semi-active problem's objective and lift-off constraint on a bump: rel 1e-5
    of central differences. (On a random road the clipped law switches thousands of times; the
    discrete map is then piecewise smooth on a scale finer than the difference step.)"""
    sky = rj.paper_vehicle().replace(
        semi_active="skyhook", c_sky=2000.0, c_min=100.0, c_max=3000.0, tyre_lift_off=True
    )
    road = rj.EventRoad(height=0.05, length=0.5, position=0.5)
    problem = rj.DesignProblem(
        variables=(rj.Parameter("c_sky", 200.0, 8000.0),),
        scenarios=(rj.Condition(road=road, speed=SPEED, duration=0.5, dt=2e-3, t_start=0.0),),
        vehicle=sky,
        domain="time",
        max_susp_defl_rms=None,
        max_tyre_load_ratio=None,
        max_lift_off_fraction=0.01,
    )

    def objective(x):
        f, g = problem.evaluate(problem.vehicle_from_design(x))
        return f + jnp.sum(g)

    _check_gradient(jax.jit(jax.value_and_grad(objective)), np.array([2000.0]), 1e-5)


# --- element laws against hand computations ------------------------------------------------------


def test_damper_table_and_semi_active_law():
    v = jnp.array([-2.0, -1.0, -0.3, -0.1, 0.0, 0.15, 1.0, 1.5])
    f = np.asarray(rj.damper_force(jnp.array(TABLE_V), jnp.array(TABLE_F), v))
    # By hand: ends extrapolated with the end slopes (300/0.7 and 600/0.7 N s/m).
    expect = [-500 - 300 / 0.7, -500, -200, -200 / 3, 0, 300, 1200, 1200 + 0.5 * 600 / 0.7]
    np.testing.assert_allclose(f, expect, rtol=1e-12)
    # Skyhook: desired c_sky v_body, clipped to [c_min, c_max] times the rate.
    F = rj.semi_active_force("skyhook", 0.5, 0.1, 0.4, 1000.0, None, 100.0, 3000.0)
    assert float(F) == pytest.approx(500.0)  # 500 within [40, 1200]
    F = rj.semi_active_force("skyhook", 0.5, 0.9, -0.4, 1000.0, None, 100.0, 3000.0)
    assert float(F) == pytest.approx(-40.0)  # wrong sign: least damping c_min * rate
    F = rj.semi_active_force("groundhook", 0.0, -0.5, 0.5, None, 4000.0, 100.0, 3000.0)
    assert float(F) == pytest.approx(1500.0)  # 2000 desired, capped at c_max * rate
    F = rj.semi_active_force("hybrid", 0.2, -0.1, 0.3, 1000.0, 1000.0, 100.0, 3000.0)
    assert float(F) == pytest.approx(300.0)


def test_metrics_stream_the_histories_and_an_invalid_design_is_nan(bump_run):
    """simulate_metrics against the stored histories; in the same batch a negative gap (checks
    are skipped on batched leaves built without the constructor) gives NaN, not a number."""
    v, r = bump_run
    batch = jax.tree.map(lambda x: jnp.stack([x, x]), v)
    batch = jax.tree_util.tree_map_with_path(
        lambda p, x: x.at[1].set(-0.01) if jax.tree_util.keystr(p) == ".bump_stops.gap" else x,
        batch,
    )
    chans = ("seat_acc", "bump_stop_force_1", "lift_off_1")
    for t_start in (0.0, 0.5):
        m = rj.simulate_metrics(batch, BUMP, **RUN, channels=chans, t_start=t_start)
        assert isinstance(m, rj.Metrics)
        keep = np.asarray(r.t) >= t_start - 1e-12
        for c in chans:
            y = np.asarray(r[c])[keep]
            assert float(m.rms[c][0]) == pytest.approx(np.sqrt(np.mean(y**2)), rel=1e-12)
            assert float(m.peak[c][0]) == pytest.approx(np.max(np.abs(y)), rel=1e-12)
            assert np.isnan(float(m.rms[c][1]))
        fraction = np.mean(np.asarray(r["lift_off_1"])[keep])
        assert float(m.rms["lift_off_1"][0]) ** 2 == pytest.approx(fraction)


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        (dict(bump_stop_gap=-0.01, bump_stop_k=1e5), "bump_stop_gap"),
        (dict(rebound_stop_gap=0.02, rebound_stop_k=-1.0), "rebound_stop_k"),
        (
            dict(damper_front_velocity=[-1.0, 0.0, 0.5, 0.4], damper_front_force=[-1, 0, 1, 2]),
            "damper_front_velocity",
        ),
        (
            dict(damper_rear_velocity=[-1.0, 0.0, 1.0], damper_rear_force=[-1.0, 0.0, -2.0]),
            "damper_rear_force",
        ),
        (dict(damper_front_velocity=[0.0], damper_front_force=[0.0]), "damper_front_velocity"),
        (
            dict(damper_front_velocity=[-1.0, 0.0, 1.0], damper_front_force=[-1.0, 0.0, np.nan]),
            "damper_front_force",
        ),
        (dict(semi_active="skyhook", c_sky=1e3, c_min=2e3, c_max=1e3), "c_min"),
        (dict(semi_active="bangbang"), "semi_active"),
    ],
)
def test_bad_fields_raise_naming_the_field(changes, field):
    with pytest.raises(ValueError, match=field):
        rj.paper_vehicle().replace(**changes)


def test_vehicle_file_round_trip_and_cli(tmp_path, capsys):
    path = tmp_path / "nl.toml"
    path.write_text(
        "bump_stop_gap = 0.02\nbump_stop_k = 150000.0\ntyre_lift_off = true\n"
        "[damper.front]\nvelocity = [-1.0, 0.0, 1.0]\nforce = [-500.0, 0.0, 1200.0]\n"
    )
    v = rj.load_vehicle(path)
    assert v.tyre_lift_off and float(v.damper_front_force[2]) == 1200.0
    rj.save_vehicle(v, tmp_path / "again.toml")
    assert rj.load_vehicle(tmp_path / "again.toml") == v
    out = tmp_path / "h.csv"
    run = ["--vehicle", str(path), "--road", "bump:0.06:0.5", "--duration", "1.2", "--dt", "0.002"]
    run += ["--set", "rebound_stop_gap=0.03", "--set", "rebound_stop_k=1e5"]
    damper_png = tmp_path / "damper.png"
    assert (
        main(["simulate", *run, "--out", str(out), "--plot", "--damper-plot", str(damper_png)]) == 0
    )
    header = out.read_text().splitlines()[0].split(",")
    assert (
        "seat_acc" in header
        and "bump_stop_force_1" in header
        and len(out.read_text().splitlines()) == 1 + 601
    )
    assert out.with_suffix(".png").stat().st_size > 10_000 and damper_png.stat().st_size > 10_000
    capsys.readouterr()
    # comfort --method time simulates the nonlinear vehicle: its a_w is the simulated history's.
    assert main(["comfort", *run, "--method", "time", "--t-start", "0.1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["solver"] == "nonlinear"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    seat = data[:, header.index("seat_acc")]
    weighted = rj.weight_signal(seat, 0.002, "Wk")[data[:, 0] >= 0.1 - 1e-9]
    assert res["seat"]["aw"] == pytest.approx(np.sqrt(np.mean(weighted**2)), rel=1e-6)
    assert main(["comfort", "--vehicle", str(path), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["solver"] == "linearised"
    note = captured.err.strip().splitlines()
    # One note that the frequency method linearises (and, on this road, the lift-off warning).
    notes = [line for line in note if "linearises" in line]
    assert len(notes) == 1 and "--method time" in notes[0]
    assert all("linearises" in line or "lift" in line for line in note)
    bad = tmp_path / "bad.toml"
    bad.write_text("[damper.rear]\nvelocity = [-1.0, 0.0, 1.0]\nforce = [-500.0, 0.0, -1.0]\n")
    out2 = tmp_path / "never.csv"
    assert main(["simulate", "--vehicle", str(bad), "--out", str(out2)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damper_rear_force" in err[0]
    assert not out2.exists()
    assert (
        main(
            ["simulate", "--set", "bump_stop_gap=-1", "--set", "bump_stop_k=1", "--out", str(out2)]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bump_stop_gap" in err[0]
    assert not out2.exists()
    json.dumps(v.to_dict())  # plain values


def test_the_guide_problem_file_loads(tmp_path):
    """The problem file printed in docs/guides/nonlinear.md is a valid time-domain problem."""
    guide = (Path(__file__).resolve().parent.parent / "docs/guides/nonlinear.md").read_text()
    block = next(b for b in guide.split("```toml")[1:] if "[[variables]]" in b).split("```")[0]
    path = tmp_path / "semi.toml"
    path.write_text(block)
    problem = rj.load_problem(path)
    assert problem.domain == "time" and problem.variable_names == ("c_sky", "c_max")
    road, event = problem.scenarios
    assert (road.seed, road.dt, road.duration) == (7, 0.002, 6.0)
    assert isinstance(event.road, rj.EventRoad) and event.weight == 0.5
    assert problem.max_bump_stop_force == 1500.0 and problem.vehicle.semi_active == "skyhook"
    rj.save_problem(problem, tmp_path / "again.toml")  # the seed stays an integer
    assert rj.load_problem(tmp_path / "again.toml") == problem


# --- stiff stops resolved, coarse steps refused or warned (issue 39 items 1 and 2) -------------

STIFF_SPEED = 40 / 3.6  # m/s: --road bump:0.08:0.5 --speed-kmh 40
STIFF_BUMP = rj.EventRoad(height=0.08, length=0.5, position=1.0)


def _stiff_reference(v, k_stop, gap, dt, duration):
    """solve_ivp Radau (rtol 1e-10, exact Jacobian) of the linear model from its potential and
    dissipation (tests/helpers.py) plus a bump stop along each suspension row."""
    from helpers import corner_xy, reference_matrices

    M, C, K, K_road, C_road = (np.asarray(a, dtype=float) for a in reference_matrices(v))
    m = np.diag(M)
    x, y = (np.asarray(a, dtype=float) for a in corner_xy(v))
    S = np.zeros((4, 10))  # suspension extension: bounce + x pitch + y roll - wheel
    for i in range(4):
        S[i, 3], S[i, 4], S[i, 5], S[i, 6 + i] = 1.0, x[i], y[i], -1.0
    lf, lr = float(v.l_front), float(v.l_rear)
    h, length = float(STIFF_BUMP.height), float(STIFF_BUMP.length)

    def road(t):
        u, ud = np.zeros(4), np.zeros(4)
        for i, delay in enumerate([0.0, 0.0, lf + lr, lf + lr]):
            s = STIFF_SPEED * t - float(STIFF_BUMP.position) - delay
            if 0.0 <= s <= length:
                u[i] = h * np.sin(np.pi * s / length)
                ud[i] = h * np.pi / length * STIFF_SPEED * np.cos(np.pi * s / length)
        return u, ud

    def rhs(t, z):
        q, qd = z[:10], z[10:]
        u, ud = road(t)
        f = -K @ q - C @ qd + K_road @ u + C_road @ ud
        f += S.T @ (k_stop * np.maximum(-(S @ q) - gap, 0.0))  # compression pushes apart
        return np.concatenate([qd, f / m])

    def jac(t, z):
        stiff = K + sum(k_stop * np.outer(r, r) for r in S if -(r @ z[:10]) > gap)
        J = np.zeros((20, 20))
        J[:10, 10:] = np.eye(10)
        J[10:, :10], J[10:, 10:] = -stiff / m[:, None], -C / m[:, None]
        return J

    t = np.arange(int(round(duration / dt)) + 1) * dt
    sol = solve_ivp(
        rhs, (0.0, t[-1]), np.zeros(20), method="Radau", jac=jac, t_eval=t, rtol=1e-10,
        atol=1e-12, max_step=2e-3,
    )  # fmt: skip
    assert sol.success
    Z = sol.y.T
    acc = np.array([rhs(tk, zk)[10:] for tk, zk in zip(t, Z, strict=True)])
    U = np.array([road(tk)[0] for tk in t])
    k_t = np.broadcast_to(np.asarray(v.k_tyre, dtype=float), (4,))
    return {
        "seat_acc": acc[:, 2],
        **{f"susp_defl_{i + 1}": Z[:, :10] @ S[i] for i in range(4)},
        **{f"tyre_force_{i + 1}": k_t[i] * (U[:, i] - Z[:, 6 + i]) for i in range(4)},
    }


@pytest.mark.parametrize("k_stop", [1e7, 1e8, 1e9])
def test_stiff_bump_stops_against_radau_at_the_default_step(k_stop):
    """8 cm bump at 40 km/h, default 1 ms step: within 2 % of peak of Radau up to 1e9 N/m (before
    issue 39 the 1e9 N/m stop gave 1311 m/s^2 against 8.41 at the seat)."""
    v = rj.paper_vehicle().replace(bump_stop_gap=0.02, bump_stop_k=k_stop)
    dt, duration = 1e-3, 0.8  # both axles cross the bump and the body settles back
    ref = _stiff_reference(v, k_stop, 0.02, dt, duration)
    got = rj.simulate(
        v, STIFF_BUMP, speed=STIFF_SPEED, duration=duration, dt=dt,
        channels=(*ref, "bump_stop_force_1"),
    )  # fmt: skip
    assert np.max(np.asarray(got["bump_stop_force_1"])) > 1000.0  # the stop engages
    for c, r in ref.items():
        err = np.max(np.abs(np.asarray(got[c]) - r)) / np.max(np.abs(r))
        assert err < 0.02, (c, k_stop, err)


def test_substeps_follow_the_stiffest_design_and_soft_designs_keep_one():
    """Soft stops keep one Tsit5 step a millisecond (today's numbers); a batch takes its stiffest
    design's count, h |lambda| <= 0.2 with |lambda| from the stiffnesses (sqrt(k / m))."""
    from ride_jax._response import nonlinear as nl

    soft = _nonlinear_vehicle()
    assert nl._substeps(nl._flatten(soft)[0], 1e-3, 1e-3) == 1
    assert nl._substeps(nl._flatten(rj.paper_vehicle())[0], 1e-3, 1e-3) == 1
    stiff = soft.replace(bump_stop_k=1e9)
    batch = jax.tree.map(lambda a, b: jnp.stack([jnp.asarray(a), jnp.asarray(b)]), soft, stiff)
    count = nl._substeps(nl._flatten(batch)[0], 1e-3, 1e-3)
    # The wheel on its tyre and the stop, against the body corner (1 / mu = 1/m_u + 1/m_corner).
    lf, m_u = float(stiff.l_front), 50.0
    inv_mu = 1 / m_u + 1 / float(stiff.m_sprung) + lf**2 / float(stiff.I_pitch) + 0.25 / 637.26
    c = 600.0 / 0.3  # the front table's steepest segment, N s/m
    rate = np.sqrt(150000.0 / m_u + (15000.0 + 1e9) * inv_mu) + c * inv_mu
    assert count == int(np.ceil(1e-3 * rate / 0.2)) == 24
    # An infinite gap never engages: its stiffness does not count.
    never = stiff.replace(bump_stop_gap=np.inf)
    assert nl._substeps(nl._flatten(never)[0], 1e-3, 1e-3) == 1


def test_an_unresolvable_stop_is_nan_with_a_warning_and_the_rest_of_the_batch_is_unchanged():
    soft = _nonlinear_vehicle()
    rigid = soft.replace(bump_stop_k=1e15)  # ~4.6e6 1/s: over MAX_SUBSTEPS steps a sample
    batch = jax.tree.map(lambda a, b: jnp.stack([jnp.asarray(a), jnp.asarray(b)]), soft, rigid)
    run = dict(speed=SPEED, duration=0.3, dt=1e-3, channels=("seat_acc", "susp_defl_1"))
    with pytest.warns(RuntimeWarning, match="need more than 1024 Tsit5 steps"):
        got = rj.simulate(batch, BUMP, **run)
    alone = rj.simulate(soft, BUMP, **run)
    assert np.all(np.isnan(np.asarray(got["seat_acc"])[1]))
    np.testing.assert_allclose(got["seat_acc"][0], alone["seat_acc"], rtol=1e-12, atol=1e-12)


def test_a_traced_stiff_design_is_nan_not_a_finite_wrong_number():
    """Inside the caller's jit the substeps cannot follow the design: one a millisecond, and a
    1e9 N/m stop (h |lambda| ~ 4.7) is NaN; a soft one runs as before."""
    base = rj.paper_vehicle().replace(bump_stop_gap=0.02, bump_stop_k=1e5)

    @jax.jit
    def peak(k):
        r = rj.simulate(
            base.replace(bump_stop_k=k), STIFF_BUMP, speed=STIFF_SPEED, duration=0.4, dt=1e-3,
            channels=("seat_acc",),
        )  # fmt: skip
        return jnp.max(jnp.abs(r["seat_acc"]))

    assert np.isnan(float(peak(1e9)))
    direct = rj.simulate(
        base, STIFF_BUMP, speed=STIFF_SPEED, duration=0.4, dt=1e-3, channels=("seat_acc",)
    )
    assert float(peak(1e5)) == pytest.approx(float(np.max(np.abs(direct["seat_acc"]))), rel=1e-12)
    # A caller that traces later picks the step from the concrete designs first.
    from ride_jax._response.nonlinear import resolving_max_step, time_metrics

    stiff = base.replace(bump_stop_k=1e9)
    max_step = resolving_max_step(stiff, 1e-3)
    assert max_step == pytest.approx(1e-3 / 24, rel=1e-12)
    run = dict(speed=STIFF_SPEED, duration=0.4, dt=1e-3, max_step=max_step)
    traced = jax.jit(lambda v: time_metrics(v, STIFF_BUMP, **run).seat_peak_acc)(stiff)
    concrete = time_metrics(stiff, STIFF_BUMP, speed=STIFF_SPEED, duration=0.4, dt=1e-3)
    assert float(traced) == pytest.approx(float(concrete.seat_peak_acc), rel=1e-12)


def test_comfort_time_refuses_a_dt_that_cannot_carry_the_weighting(capsys):
    """Nyquist 1 / (2 dt) below 80 Hz (ISO 2631-1's band): refused in one line naming --dt."""
    assert main(["comfort", "--method", "time", "--dt", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dt must be <= 0.00625 s" in err[0] and "80 Hz" in err[0], err
    assert main(["comfort", "--method", "time", "--dt", "0.007", "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dt" in err[0], err
    from ride_jax._comfort.weighting import check_weighting_dt

    assert check_weighting_dt(1 / 160) == 1 / 160  # exactly 80 Hz Nyquist is enough
    with pytest.raises(ValueError, match=r"^dt must be <= 0.00625 s"):
        check_weighting_dt(0.01)
    with pytest.raises(ValueError, match=r"^dt must be <= 0.00625 s"):
        rj.nonlinear_objectives(_nonlinear_vehicle(), BUMP, speed=SPEED, duration=1.0, dt=0.01)


def test_time_metrics_refuse_a_keyword_of_the_simulation_they_do_not_take():
    """time_metrics and nonlinear_objectives forward the run (speed, duration, dt, key,
    max_step) to the simulation, and nothing else: simulate's ``channels`` and ``max_bytes``
    are refused as a misspelt keyword is, before any work."""
    run = dict(speed=SPEED, duration=1.0, dt=1e-3)
    for extra in ({"channels": ("seat_acc",)}, {"max_bytes": 1e9}):
        with pytest.raises(TypeError, match=f"unexpected keyword argument '{next(iter(extra))}'"):
            rj.time_metrics(_nonlinear_vehicle(), BUMP, **run, **extra)
        with pytest.raises(TypeError, match="unexpected keyword argument"):
            rj.nonlinear_objectives(_nonlinear_vehicle(), BUMP, **run, **extra)
    with pytest.raises(TypeError, match="durration"):
        rj.time_metrics(_nonlinear_vehicle(), BUMP, speed=SPEED, durration=1.0, dt=1e-3)


def test_simulate_and_sweep_warn_of_a_dt_coarse_against_the_fastest_mode(tmp_path, capsys):
    """dt > 1 / (10 f_max), f_max ~ 11.3 Hz for the paper's vehicle (a 71 1/s estimate of the
    9.4 Hz highest mode): one warning line naming --dt, the run still done (exit 0)."""
    out = tmp_path / "s.csv"
    run = ["--road", "bump:0.06:0.5", "--duration", "2", "--out", str(out)]
    assert main(["simulate", *run, "--dt", "0.2"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ride-jax: warning: --dt = 0.2 s is coarse"), err
    assert "use --dt <= 0.0088 s" in err[0] and out.exists()
    assert main(["simulate", *run, "--dt", "0.005"]) == 0
    assert "--dt" not in capsys.readouterr().err  # 0.005 s: 18 samples a period, no warning
    sweep = ["sweep", "--n", "2", "--vary", "k_susp=14000:16000", "--road", "bump:0.06:0.5"]
    sweep += ["--duration", "1", "--t-start", "0.1", "--out", str(tmp_path / "w.csv")]
    assert main([*sweep, "--dt", "0.05"]) == 0
    err = [e for e in capsys.readouterr().err.splitlines() if "warning" in e]  # not the progress
    assert len(err) == 1 and "ride-jax: warning: --dt = 0.05 s is coarse" in err[0], err
    from ride_jax._response.nonlinear import CoarseStepWarning

    with pytest.warns(CoarseStepWarning, match="dt = 0.02 s is coarse"):
        rj.simulate(rj.paper_vehicle(), BUMP, speed=SPEED, duration=1.0, dt=0.02)
    with pytest.warns(CoarseStepWarning, match="dt = 0.02 s is coarse"):  # the nonlinear branch
        rj.simulate(_nonlinear_vehicle(), BUMP, speed=SPEED, duration=0.5, dt=0.02)
    # Bad input is an error with no warning before it, on either branch.
    for vehicle in (rj.paper_vehicle(), _nonlinear_vehicle()):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CoarseStepWarning)
            with pytest.raises(ValueError, match="duration"):
                rj.simulate(vehicle, BUMP, speed=SPEED, duration=-1.0, dt=0.02)
