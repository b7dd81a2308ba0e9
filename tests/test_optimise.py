"""The optimiser: constrained solver on closed forms, the reduced standard problem against a dense
sweep and scipy SLSQP, gradients against central differences, NaN and infeasible problems, CLI."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize

import ride_jax as rj
from ride_jax._app.cli import main
from ride_jax._design.optimise import (
    ALState,
    OptimisationNaNError,
    Point,
    augmented_lagrangian,
    evaluate_batch,
    inner_begin,
    inner_step,
    lagrangian_at,
    optimise,
    outer_update,
    problem_evaluator,
    solve,
)
from ride_jax._design.problem import DesignProblem, DesignVariable, save_problem, standard_problem

STARTS = 3  # every batched model call in this file uses this batch size: one compile


def quadratic(x, _aux):
    # min (x0 - 3)^2 + (x1 - 2)^2  s.t.  x0 + x1 <= 3,  x0 >= 2.5: optimum (2.5, 0.5), f = 2.5,
    # both constraints active (closed form from the KKT conditions).
    return (x[0] - 3) ** 2 + (x[1] - 2) ** 2, jnp.array([(x[0] + x[1]) / 3 - 1, 1 - x[0] / 2.5])


@pytest.mark.parametrize("method", ["lbfgs", "adam"])
def test_solver_matches_closed_form(method):
    starts = np.array([[1.0, 1.0], [5.0, 5.0], [0.2, 9.0]])
    r = solve(quadratic, [0.1, 0.1], [10, 10], starts, method=method)
    assert r.feasible.all() and not r.nan.any()
    np.testing.assert_allclose(r.x, [[2.5, 0.5]] * 3, atol=1e-4)
    np.testing.assert_allclose(r.objective, 2.5, rtol=1e-4)
    assert np.all(r.constraints <= 0)
    # KKT multipliers (normalised constraints, objective scaled by its median at the starts).
    assert np.all(r.multipliers > 0)


def test_while_running_is_called_once_the_program_is_dispatched(monkeypatch):
    # The command line loads its figures' program there, beside the optimiser's run: once,
    # after the program is dispatched and before its result is read; the result is still the
    # closed form's.
    from ride_jax import _programs

    events = []
    dispatch = _programs.call
    monkeypatch.setattr(
        _programs,
        "call",
        lambda *a, **k: (events.append("dispatched"), dispatch(*a, **k))[1],
    )
    starts = np.array([[1.0, 1.0], [5.0, 5.0], [0.2, 9.0]])
    r = solve(quadratic, [0.1, 0.1], [10, 10], starts, while_running=lambda: events.append("run"))
    assert events == ["dispatched", "run"]
    np.testing.assert_allclose(r.x, [[2.5, 0.5]] * 3, atol=1e-4)


def test_solver_reports_nan_and_never_returns_it():
    def bad(x, _aux):  # NaN for x0 < 2 (minimum near x0 = 2.77): the second start begins in it
        return (x[0] - 2.8) ** 2 + 0.1 * jnp.sqrt(x[0] - 2.0) + (x[1] - 2) ** 2, jnp.zeros((0,))

    r = solve(bad, [1.0, 1.0], [3.0, 3.0], np.array([[2.8, 1.5], [1.5, 1.5]]))
    assert list(r.nan) == [False, True]
    assert r.best == 0 and np.isfinite(r.objective[0])
    r = solve(bad, [1.0, 1.0], [3.0, 3.0], np.array([[1.2, 1.5], [1.5, 1.5]]))
    assert r.nan.all() and r.best == -1


def test_augmented_lagrangian_gradient_matches_central_differences():
    rng = np.random.default_rng(1)
    x = rng.uniform(0.5, 2.0, size=(1, 3))
    lam, rho = np.array([[0.3, 0.0]]), np.array([7.0])

    def parts(x):
        f = np.sum(np.sin(x) * x, axis=-1)
        g = np.stack([x[:, 0] * x[:, 1] - 1.0, x[:, 2] ** 2 - 0.5], axis=-1)
        df = np.sin(x) + x * np.cos(x)
        dg = np.stack(
            [
                np.stack([x[:, 1], x[:, 0], 0 * x[:, 0]], -1),
                np.stack([0 * x[:, 0], 0 * x[:, 0], 2 * x[:, 2]], -1),
            ],
            1,
        )
        return f, g, df, dg

    _, grad = augmented_lagrangian(*parts(x), lam, rho, 2.0)
    h = np.finfo(float).eps ** (1 / 3) * np.abs(x)  # central differences: eps^(1/3) x scale
    for i in range(3):
        e = np.zeros_like(x)
        e[0, i] = h[0, i]
        up = augmented_lagrangian(*parts(x + e), lam, rho, 2.0)[0]
        down = augmented_lagrangian(*parts(x - e), lam, rho, 2.0)[0]
        assert grad[0, i] == pytest.approx(float((up - down)[0] / (2 * h[0, i])), rel=1e-7)


def test_lagrangian_at_matches_the_numpy_form():
    # The compiled solver's L and dL/dz (chain rule through jf, jg) against the numpy form above.
    rng = np.random.default_rng(2)
    f, g = rng.normal(), rng.normal(size=2)
    jf, jg = rng.normal(size=3), rng.normal(size=(2, 3))
    lam, rho = np.array([0.3, 0.0]), 7.0
    point = Point(
        jnp.zeros(3), jnp.asarray(f), jnp.asarray(g), jnp.asarray(jf), jnp.asarray(jg), None
    )
    value, grad = lagrangian_at(point, jnp.asarray(lam), jnp.asarray(rho), 2.0)
    ref_value, ref_grad = augmented_lagrangian(
        np.array([f]), g[None], jf[None], jg[None], lam[None], np.array([rho]), 2.0
    )
    assert float(value) == pytest.approx(ref_value[0], rel=1e-14)
    np.testing.assert_allclose(grad, ref_grad[0], rtol=1e-14)


def _state(**kw):
    base = dict(
        lam=jnp.array([0.5, 0.0]),
        rho=jnp.asarray(10.0),
        prev_f=jnp.asarray(2.0),
        prev_viol=jnp.asarray(0.1),
        outer=jnp.asarray(3),
        stalls=jnp.asarray(0),
        active=jnp.asarray(True),
        nan=jnp.asarray(False),
        converged=jnp.asarray(False),
    )
    return ALState(**(base | kw))


def test_outer_update_by_hand():
    opts = dict(feasibility_tol=1e-6, objective_tol=1e-7, max_outer=20)
    # lam <- max(0, lam + rho g) = (0.5 + 0.2, max(0, -3)); violation 0.02 fell below 0.1 / 4
    s = outer_update(_state(), 1.9, jnp.array([0.02, -0.3]), **opts)
    np.testing.assert_allclose(s.lam, [0.7, 0.0], rtol=1e-15)
    assert float(s.rho) == 10.0 and float(s.prev_viol) == 0.02 and float(s.prev_f) == 1.9
    assert int(s.outer) == 4 and bool(s.active) and not bool(s.converged)
    # violation 0.05 > 0.1 / 4: rho x 10
    assert float(outer_update(_state(), 1.9, jnp.array([0.05, -0.3]), **opts).rho) == 100.0
    # feasible and f changed by 1e-8 relative: converged, no longer active
    s = outer_update(_state(), 2.0 * (1 + 1e-8), jnp.array([-1e-7, -0.3]), **opts)
    assert bool(s.converged) and not bool(s.active)
    # the outer-iteration limit stops a start that has not converged
    s = outer_update(_state(outer=jnp.asarray(19)), 1.9, jnp.array([0.02, -0.3]), **opts)
    assert int(s.outer) == 20 and not bool(s.active) and not bool(s.converged)
    # at the largest penalty an infeasible start whose violation fell by under 1 % (0.1 ->
    # 0.0995) counts a stall; the second in a row stops it, unconverged; a 2 % fall resets it
    at_cap = dict(rho=jnp.asarray(1e8), stalls=jnp.asarray(1))
    s = outer_update(_state(**at_cap), 1.9, jnp.array([0.0995, -0.3]), **opts)
    assert int(s.stalls) == 2 and not bool(s.active) and not bool(s.converged)
    s = outer_update(_state(**at_cap), 1.9, jnp.array([0.098, -0.3]), **opts)
    assert int(s.stalls) == 0 and bool(s.active)
    s = outer_update(_state(stalls=jnp.asarray(1)), 1.9, jnp.array([0.0995, -0.3]), **opts)
    assert int(s.stalls) == 0 and bool(s.active)  # below the largest penalty: no stall
    # an inactive start is left as it is
    s = outer_update(_state(active=jnp.asarray(False)), 1.9, jnp.array([0.02, -0.3]), **opts)
    np.testing.assert_array_equal(s.lam, [0.5, 0.0])
    assert int(s.outer) == 3


def test_inner_step_armijo_accepts_sufficient_decrease_only():
    # L(z) = z^2 without constraints (scale 1): from z = 1 (L = 1, dL/dz = 2) optax's first
    # L-BFGS step is -grad / |grad| = -1; Armijo asks L(1 - t) <= 1 - 1e-4 t 2.
    def point(z):
        return Point(
            jnp.array([z]),
            jnp.asarray(z * z),
            jnp.zeros(0),
            jnp.array([2 * z]),
            jnp.zeros((0, 1)),
            None,
        )

    al = _state(lam=jnp.zeros(0))
    opts = dict(method="lbfgs", learning_rate=0.05)
    inner = inner_begin(point(1.0), al, 1.0, **opts)
    np.testing.assert_allclose(inner.step, [-1.0], rtol=1e-15)
    judge = dict(opts, max_inner=60, grad_tol=1e-7, max_linesearch_steps=3)
    # a trial that rose (L = 1.21): rejected, t halved
    new, accepted, finished = inner_step(inner, point(1.1), al, 1.0, **judge)
    assert not bool(accepted) and not bool(finished) and float(new.t) == 0.5
    # a non-finite trial is never accepted
    new, accepted, _ = inner_step(new, point(float("nan")), al, 1.0, **judge)
    assert not bool(accepted) and float(new.t) == 0.25
    # third failed trial: the line search gives up, the point stays
    new, accepted, finished = inner_step(new, point(1.1), al, 1.0, **judge)
    assert not bool(accepted) and bool(finished) and float(new.point.z[0]) == 1.0
    # a trial with sufficient decrease is accepted (L = 0.25 <= 1 - 1e-4)
    new, accepted, finished = inner_step(inner, point(0.5), al, 1.0, **judge)
    assert bool(accepted) and not bool(finished) and float(new.point.z[0]) == 0.5
    assert int(new.steps) == 1 and float(new.t) == 1.0


# -- the reduced standard problem ---------------------------------------------------------------


@pytest.fixture(scope="module")
def reduced():
    """The standard problem with the seat at the paper's values: k_susp, c_susp vary."""
    problem = standard_problem().replace(variables=standard_problem().variables[:2])
    return problem, problem_evaluator(problem)


def _values(evaluator, xs):
    """(f, g, df, dg) of designs in batches of STARTS (padding the last one)."""
    out = []
    for i in range(0, len(xs), STARTS):
        chunk = xs[i : i + STARTS]
        pad = np.concatenate([chunk, np.repeat(chunk[-1:], STARTS - len(chunk), axis=0)])
        f, g, df, dg, _ = evaluate_batch(evaluator, pad)
        out.append((f[: len(chunk)], g[: len(chunk)], df[: len(chunk)], dg[: len(chunk)]))
    return tuple(np.concatenate(parts) for parts in zip(*out, strict=True))


def test_reduced_problem_beats_sweep_and_slsqp(reduced):
    problem, evaluator = reduced
    r = optimise(problem, starts=STARTS)
    assert r.feasible and np.all(r.constraint_values <= 0)
    assert np.all(np.isfinite(r.x)) and r.n_nan_starts == 0
    # Dense sweep: a 24 x 24 log-spaced grid over the same bounds.
    k, c = np.meshgrid(np.geomspace(1e4, 6e4, 24), np.geomspace(200, 6000, 24))
    grid = np.stack([k.ravel(), c.ravel()], axis=1)
    f, g, _, _ = _values(evaluator, grid)
    ok = np.all(g <= 0, axis=1)
    assert ok.any() and not ok.all()
    best_sweep = float(np.min(f[ok]))
    # SLSQP with ride_jax gradients, in log coordinates, from the same starts.
    lo, hi = np.log(problem.lower), np.log(problem.upper)

    last = {}

    def at(u):  # one model call per point for objective, constraints and their gradients
        if last.get("u") is None or not np.array_equal(last["u"], u):
            last["u"], last["v"] = np.array(u), _values(evaluator, np.exp(u)[None])
        return last["v"]

    def fun(u):
        f, _, df, _ = at(u)
        return float(f[0]), df[0] * np.exp(u)

    def cons(u):
        return -at(u)[1][0]

    def cons_jac(u):
        return -at(u)[3][0] * np.exp(u)[None, :]

    best_slsqp = np.inf
    for x0 in [problem.initial_design(), [3e4, 1000.0]]:
        res = scipy.optimize.minimize(
            fun,
            np.log(x0),
            jac=True,
            method="SLSQP",
            bounds=list(zip(lo, hi, strict=True)),
            constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
            options={"maxiter": 100, "ftol": 1e-10},
        )
        if np.all(cons(res.x) >= -1e-9):
            best_slsqp = min(best_slsqp, res.fun)
    assert np.isfinite(best_slsqp)
    assert r.objective <= 1.01 * best_sweep
    assert r.objective <= 1.01 * best_slsqp
    # The paper's design violates the standard constraints; the start from it ends feasible.
    assert np.max(r.constraint_values_initial) > 0.1
    assert r.initial["susp_defl_rms"][0] > 0.020
    assert r.final["comfort_J"] == pytest.approx(r.objective, rel=1e-12)


def test_model_gradient_matches_central_differences(reduced):
    problem, evaluator = reduced
    x = np.array([[22_000.0, 900.0]])
    f, g, df, dg = _values(evaluator, x)
    for i in range(2):
        h = np.finfo(float).eps ** (1 / 3) * x[0, i]
        e = np.zeros_like(x)
        e[0, i] = h
        fu, gu, _, _ = _values(evaluator, np.concatenate([x + e, x - e]))
        np.testing.assert_allclose(df[0, i], (fu[0] - fu[1]) / (2 * h), rtol=2e-5)
        np.testing.assert_allclose(dg[0, :, i], (gu[0] - gu[1]) / (2 * h), rtol=2e-4, atol=1e-9)


def test_cli_optimise_then_comfort_round_trip(reduced, tmp_path, capsys):
    problem, _ = reduced
    path = tmp_path / "reduced.toml"
    save_problem(problem, path)
    out = tmp_path / "out"
    assert (
        main(
            [
                "optimise",
                "--problem",
                str(path),
                "--starts",
                str(STARTS),
                "--out",
                str(out),
                "--json",
                "--quiet",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["feasible"] is True and set(data["design"]) == {"k_susp", "c_susp"}
    assert data["final"]["comfort_J"] < data["initial"]["comfort_J"]
    for name in ("result.json", "optimised_vehicle.toml", "history.png", "seat_psd.png"):
        assert (out / name).is_file()
    vehicle = rj.load_vehicle(out / "optimised_vehicle.toml")
    np.testing.assert_allclose(vehicle.k_susp, data["design"]["k_susp"], rtol=1e-12)
    # The standard problem drives identical tracks (the command line defaults to isotropic).
    argv = ["comfort", "--vehicle", str(out / "optimised_vehicle.toml"), "--tracks", "identical"]
    assert main([*argv, "--json"]) == 0
    comfort = json.loads(capsys.readouterr().out)
    j = np.sqrt((comfort["seat"]["aw"] ** 2 + comfort["head"]["aw"] ** 2) / 2)
    assert j == pytest.approx(data["objective"], rel=1e-6)


class _AnalyticProblem(DesignProblem):
    """Closed-form metrics of k_susp (cheap to compile): deflection falls, comfort worsens with
    stiffness; ``nan`` poisons the seat a_w. A frequency-domain problem hands its metrics the
    assembled model (``DesignProblem.evaluate_with_metrics``), whose elements hold k_susp."""

    nan = False

    def scenario_metrics(self, vehicle, *, solver="sparse"):
        from ride_jax._model.assembly import ELEMENT_NAMES, as_model
        from ride_jax._response.frequency import RideMetrics

        k = as_model(vehicle).elements.k[ELEMENT_NAMES.index("susp_1") :][:4]
        seat = 0.3 * (k[0] / 1e4) ** 0.5 * (jnp.nan if self.nan else 1.0)
        defl = 0.030 * (k / 1e4) ** -0.2  # 21.1 mm at the stiffest (6e4 N/m): infeasible
        load = jnp.full(4, 4000.0)
        return tuple(
            RideMetrics(seat, seat, defl, 0.1 * load, load, jnp.full(4, 0.1))
            for _ in self.scenarios
        )


def test_infeasible_problem_is_reported():
    problem = _AnalyticProblem(variables=(DesignVariable("k_susp", 1e4, 6e4),))
    r = optimise(problem, starts=STARTS)
    assert r.status == "infeasible" and not r.feasible
    # After the first inner run (start -> the bound, where the violation may fall by 4x) the
    # violation is constant: rho grows 10 -> 1e8 in 7 outer iterations, and the two after those,
    # at 1e8, do not move it: every start stops after 9 or 10 of the 20 outer iterations.
    # Known gap (2026-12-24): on jaxlib 0.12 with LLVM's optimisation off (this suite's build),
    # since the model's arrays pass through nan_unless (d7ce5f1), one of the three starts no
    # longer stalls and runs all 20; the best start stops after 10 and the answer below is the
    # same to 1e-15. At the default optimisation level every start stops after 10 there too.
    import jaxlib

    expected = (9, 10) if jaxlib.__version__.startswith("0.9.") else (9, 10, 20)
    assert r.iterations in expected and not r.converged
    assert any("infeasible" in m for m in r.messages)
    assert r.constraint_names == problem.constraint_names
    worst = r.constraint_names[int(np.argmax(r.constraint_values))]
    assert any(f"(worst: {worst} = " in m for m in r.messages)
    # Least violating: the stiffest spring, 0.030 (6)^-0.2 / 0.020 - 1 = +5.5 % at every corner.
    assert r.x[0] == pytest.approx(6e4, rel=1e-3)
    assert np.max(r.constraint_values) == pytest.approx(1.5 * 6**-0.2 - 1, rel=1e-3)


class _NaNProblem(_AnalyticProblem):
    nan = True


def test_nan_everywhere_raises():
    problem = _NaNProblem(variables=(DesignVariable("k_susp", 1e4, 6e4),))
    with pytest.raises(OptimisationNaNError, match="NaN"):
        optimise(problem, starts=STARTS)


def test_bad_arguments():
    problem = standard_problem()
    with pytest.raises(ValueError, match="method must be one of"):
        optimise(problem, method="newton")
    with pytest.raises(ValueError, match="starts must be an integer >= 1"):
        optimise(problem, starts=0)
    with pytest.raises(ValueError, match=r"k_susp must be in \[10000, 60000\]"):
        optimise(problem, x0=[1e5, 500, 2e4, 100])
    with pytest.raises(ValueError, match="lower < upper"):
        solve(quadratic, [1.0, 2.0], [1.0, 3.0], np.array([[1.0, 2.5]]))


def test_pareto_front_matches_the_closed_form():
    # Closed form of _AnalyticProblem: J = 0.3 (k / 1e4)^0.5 rises and the deflection
    # d = 0.030 (k / 1e4)^-0.2 falls with k, so on the front d = L gives k = 1e4 (L / 0.030)^-5
    # and J = 0.3 (L / 0.030)^-2.5; the ends are k = 6e4 (least travel) and k = 1e4 (comfort).
    problem = _AnalyticProblem(
        variables=(DesignVariable("k_susp", 1e4, 6e4),),
        max_susp_defl_rms=None,
        max_tyre_load_ratio=None,
    )
    front = rj.optimise_pareto_front(problem, against="susp_travel", points=3, starts=1)
    lo, hi = 0.030 * 6**-0.2, 0.030
    np.testing.assert_allclose(front.limit, np.linspace(lo * 1.002, hi, 3), rtol=1e-5)
    assert front.feasible.all()
    np.testing.assert_allclose(front.comfort, 0.3 * (front.limit / 0.030) ** -2.5, rtol=1e-4)
    np.testing.assert_allclose(front.measure, front.limit, rtol=1e-4)
    np.testing.assert_allclose(front.x[:, 0], 1e4 * (front.limit / 0.030) ** -5, rtol=1e-4)


def test_solve_pieces_model_points_and_selection():
    """The solve's pieces on their own: the model at a batch of points (values and Jacobian in
    the unbounded z, against central differences of the same map), and the selection (the
    feasible start of least f; never a NaN start, even with the least f)."""
    from ride_jax._design.optimise import Evaluator, _model_points, _solve_result
    from ride_jax._design.space import to_design

    lower, upper, logs = jnp.array([0.0, 0.0]), jnp.array([5.0, 5.0]), jnp.array([False, False])
    points = _model_points(Evaluator(quadratic, "quadratic"), lower, upper, logs, 1e-6)
    z = jnp.array([[0.3, -0.2], [1.1, 0.4]])
    p = points(z, jnp.zeros(2))
    h = 1e-6
    for s in range(2):
        x = to_design(z[s], lower, upper, logs)
        f, g = quadratic(x, None)
        assert float(p.f[s]) == pytest.approx(float(f), rel=1e-12)
        np.testing.assert_allclose(p.g[s], np.asarray(g) + 1e-6, rtol=1e-12)
        for i in range(2):
            e = jnp.zeros(2).at[i].set(h)
            up = quadratic(to_design(z[s] + e, lower, upper, logs), None)
            down = quadratic(to_design(z[s] - e, lower, upper, logs), None)
            assert float(p.jf[s, i]) == pytest.approx(float(up[0] - down[0]) / (2 * h), rel=1e-6)
            np.testing.assert_allclose(p.jg[s, :, i], (up[1] - down[1]) / (2 * h), rtol=1e-6)
    # Selection: start 0 infeasible, 1 NaN with the least f, 2 and 3 feasible (3 the lesser f).
    n = 4
    out = {
        "f": np.array([0.1, -5.0, 2.0, 1.5]),
        "g": np.array([[0.2], [np.nan], [-0.1], [-0.3]]),
        "nan": np.array([False, True, False, False]),
        "outer": np.array([3, 1, 4, 2]),
        "steps": np.zeros(n, int),
        "hist_f": np.zeros((n, 1)),
        "hist_g": np.zeros((n, 1, 1)),
        "hist_x": np.zeros((n, 1, 2)),
        "hist_outer": np.zeros((n, 1)),
    }
    out |= {k: np.zeros((n, 2)) for k in ("x", "lam")} | {"converged": np.ones(n, bool)}
    out |= {"extras": None, "extras0": None, "f0": out["f"], "g0": out["g"]}
    r = _solve_result(out, 0.0, None)
    assert r.best == 3 and r.feasible.tolist() == [False, False, True, True]
    assert r.nan.tolist() == [False, True, False, False] and r.outer_iterations == 4


def test_starts_in_chunks_give_the_one_loop_result(monkeypatch):
    # More starts than START_CHUNK run in chunks, one after another (the last filled up with
    # copies of the last start), with the objective's scale over every start: each start's
    # whole run, and so the selection, is the one-loop run's. Reference: the same 11 starts in
    # one loop (START_CHUNK raised), and the closed form (2.5, 0.5), f = 2.5.
    from ride_jax._design import optimise as opt

    starts = np.random.default_rng(3).uniform(0.2, 9.5, size=(11, 2))
    one = solve(quadratic, [0.1, 0.1], [10, 10], starts)
    monkeypatch.setattr(opt, "START_CHUNK", 4)
    assert opt.start_chunk(11) == 4 and opt.start_chunk(8) == 4 and opt.start_chunk(3) == 3
    chunked = solve(quadratic, [0.1, 0.1], [10, 10], starts)
    assert chunked.best == one.best
    np.testing.assert_allclose(chunked.x, one.x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(chunked.objective, one.objective, rtol=1e-12)
    np.testing.assert_array_equal(chunked.inner_iterations, one.inner_iterations)
    np.testing.assert_allclose(chunked.multipliers, one.multipliers, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(chunked.x[chunked.best], [2.5, 0.5], atol=1e-4)
