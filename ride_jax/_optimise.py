"""Gradient design optimisation: bounded transform, augmented Lagrangian, optax inner solves.

How constraints are handled (so that a returned design is feasible, not a penalty compromise):

- **Bounds** by a smooth bounded transform of an unconstrained ``z``: in log space
  ``x = exp(log lo + (log hi - log lo) sigmoid(z))`` (or ``lo + (hi - lo) sigmoid(z)`` for a
  linear variable), so every iterate lies inside the bounds.
- **Inequality constraints** ``g(x) <= 0`` by the Powell-Hestenes-Rockafellar augmented Lagrangian
  ``L(z) = f(x) / f_0 + sum_i rho / 2 (max(0, g_i + lambda_i / rho)^2 - (lambda_i / rho)^2)``:
  an inner minimisation of ``L`` for fixed multipliers (optax's L-BFGS direction,
  ``optax.scale_by_lbfgs``, with a backtracking Armijo line search; or ``optax.adam``), then the
  outer update ``lambda_i <- max(0, lambda_i + rho g_i)``, with ``rho`` multiplied by 10 whenever
  the violation did not fall by 4x. At convergence the multipliers are the KKT multipliers; the
  solver aims ``feasibility_tol`` inside the limits, so converged designs meet ``g <= 0``.

Many starts run at once: the model (objective, constraints and their forward-mode Jacobian) is
``jax.vmap``-ed over the starts and jit-compiled once per problem and batch size; the optax
updates are jit-compiled too; the loops that join them run on the host (with the model inside
traced optimiser loops, a line search copies the large model graph several times over, and
compile time dominates). A start whose first point is NaN, or whose line search finds only NaN
trial points, is stopped, reported, and never chosen as the result. The result is the best
feasible start, or, when no start is feasible, the least-violating one labelled ``"infeasible"``.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._problem import DesignProblem, comfort_value
from ._vehicle import Vehicle

__all__ = [
    "History",
    "SolveResult",
    "OptimiseResult",
    "ParetoFront",
    "solve",
    "optimise",
    "optimise_pareto_front",
    "comfort_bands",
]

METHODS = ("lbfgs", "adam")
FEASIBILITY_TOL = 1e-6  # on normalised constraints: 20 mm limit -> 20 nm
ACTIVE_TOL = 1e-3  # a constraint within 0.1 % of its limit is reported active


class OptimisationNaNError(FloatingPointError):
    """Every start of an optimisation produced NaN: there is no design to return."""


# -- bounded transform ---------------------------------------------------------------------------


def _bounds_arrays(lower, upper, log_scale):
    lower = jnp.asarray(lower, dtype=float)
    upper = jnp.asarray(upper, dtype=float)
    log_scale = jnp.asarray(log_scale, dtype=bool)
    a = jnp.where(log_scale, jnp.log(jnp.where(log_scale, lower, 1.0)), lower)
    b = jnp.where(log_scale, jnp.log(jnp.where(log_scale, upper, 1.0)), upper)
    return a, b, log_scale


def to_design(z: jax.Array, lower, upper, log_scale) -> jax.Array:
    """Unconstrained ``z`` (n,) to a design ``x`` strictly inside ``[lower, upper]``."""
    a, b, log_scale = _bounds_arrays(lower, upper, log_scale)
    t = a + (b - a) * jax.nn.sigmoid(z)
    return jnp.where(log_scale, jnp.exp(t), t)


def from_design(x: jax.Array, lower, upper, log_scale, *, margin: float = 0.01) -> jax.Array:
    """Inverse of :func:`to_design`; ``x`` at or beyond a bound maps ``margin`` inside it."""
    a, b, log_scale = _bounds_arrays(lower, upper, log_scale)
    t = jnp.where(log_scale, jnp.log(jnp.maximum(x, 1e-300)), x)
    s = jnp.clip((t - a) / (b - a), margin, 1.0 - margin)
    return jnp.log(s) - jnp.log1p(-s)


# -- the compiled model --------------------------------------------------------------------------


class Evaluator:
    """A model function ``evaluate(x, aux) -> (f, g[, extras])`` with an identity ``key``.

    Equal keys share one compiled model (``jax.jit`` caches on the key), so repeated runs of the
    same problem, the experiment's sweeps and the tests compile the model once per batch size.
    """

    def __init__(self, evaluate: Callable, key: Any):
        self.evaluate = evaluate
        self.key = key

    def __call__(self, x, aux):
        return self.evaluate(x, aux)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Evaluator) and self.key == other.key


def problem_evaluator(problem: DesignProblem) -> Evaluator:
    """Objective, constraints and per-scenario metrics of ``problem`` at a design vector."""

    def evaluate(x, _aux):
        vehicle = problem.vehicle_from_design(x)
        metrics = problem.scenario_metrics(vehicle)
        return (*problem.evaluate_metrics(vehicle, metrics), metrics)

    return Evaluator(evaluate, ("problem", problem))


@functools.partial(jax.jit, static_argnums=(0,))
def _parts_jit(evaluator: Evaluator, x: jax.Array, aux: Any):
    def parts(xi, ai):
        def values(xx):
            out = evaluator(xx, ai)
            f, g = out[0], out[1]
            return (f, g), (f, g, out[2] if len(out) > 2 else None)

        (jf, jg), (f, g, extras) = jax.jacfwd(values, has_aux=True)(xi)
        return f, g, jf, jg, extras

    return jax.vmap(parts)(x, aux)


def _model_parts(evaluator: Evaluator, x: np.ndarray, aux: Any, size: int):
    """Values and forward-mode Jacobians (in x) of a batch, as numpy arrays."""
    aux = jax.tree.map(
        lambda leaf: jnp.asarray(np.broadcast_to(leaf, (size, *np.shape(leaf)[1:]))), aux
    )
    # As jax arrays: the jit cache tells numpy inputs from jax ones (a second compile).
    return jax.tree.map(np.asarray, _parts_jit(evaluator, jnp.asarray(x), aux))


def evaluate_batch(evaluator: Evaluator, x: Any, aux: Any = None):
    """``(f (B,), g (B, m), df/dx (B, n), dg/dx (B, m, n), extras)`` of designs ``x`` (B, n),
    as numpy arrays, from the model compiled once per evaluator and batch size."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return _model_parts(evaluator, x, aux, x.shape[0])


def augmented_lagrangian(f, g, df, dg, lam, rho, scale):
    """Powell-Hestenes-Rockafellar augmented Lagrangian and its gradient, batched (numpy).

    ``L = f / scale + rho / 2 sum_i (max(0, g_i + lam_i / rho)^2 - (lam_i / rho)^2)`` for
    ``f`` (B,), ``g`` (B, m), ``df`` (B, n), ``dg`` (B, m, n), ``lam`` (B, m), ``rho`` (B,).

    Returns:
        ``(L (B,), dL (B, n))``.
    """
    rho = np.asarray(rho, dtype=float)[:, None]
    shifted = np.maximum(g + lam / rho, 0.0)
    value = f / scale + 0.5 * rho[:, 0] * np.sum(shifted**2 - (lam / rho) ** 2, axis=-1)
    grad = df / scale + np.einsum("sm,smn->sn", rho * shifted, dg)
    return value, grad


def _design_and_slope(z, lower, upper, log_scale):
    """``x = to_design(z)`` and ``dx/dz`` elementwise, in numpy."""
    s = 1.0 / (1.0 + np.exp(-z))
    a = np.where(log_scale, np.log(np.where(log_scale, lower, 1.0)), lower)
    b = np.where(log_scale, np.log(np.where(log_scale, upper, 1.0)), upper)
    t = a + (b - a) * s
    x = np.where(log_scale, np.exp(t), t)
    dt = (b - a) * s * (1.0 - s)
    return x, np.where(log_scale, x * dt, dt)


# -- the constrained solver ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class History:
    """Per inner step of one start (the chosen one): ``objective`` (T,), ``constraints`` (T, m),
    ``x`` (T, n) in physical units, ``outer`` (T,) int: the outer iteration of each step."""

    objective: np.ndarray
    constraints: np.ndarray
    x: np.ndarray
    outer: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "objective": self.objective.tolist(),
            "max_constraint": (
                np.max(self.constraints, axis=1).tolist() if self.constraints.shape[1] else []
            ),
            "x": self.x.tolist(),
            "outer": self.outer.tolist(),
        }


@dataclasses.dataclass(frozen=True)
class SolveResult:
    """Outcome of :func:`solve` for every start.

    Attributes:
        x: (S, n) final designs, physical units.
        objective: (S,) objective values; constraints: (S, m).
        multipliers: (S, m) final Lagrange multipliers (of the normalised constraints, in units
            of the scaled objective).
        feasible: (S,) bool, every constraint <= 0 (the solver aims at
            ``g <= -feasibility_tol`` so that converged designs meet the limits exactly).
        nan: (S,) bool, the start produced NaN (its x is the last finite iterate).
        converged: (S,) bool, outer convergence test met.
        outer_iterations: outer iterations run; inner_iterations: (S,) total inner steps.
        best: index of the chosen start (best feasible, else least violating, never a NaN start),
            or -1 when every start produced NaN.
        history: history of each start (list of :class:`History`).
        wall_time_s: seconds, including compilation.
        extras, extras_initial: the third output of ``evaluate`` (if any) at the final designs
            and at the starts, batched over starts.
    """

    x: np.ndarray
    objective: np.ndarray
    constraints: np.ndarray
    multipliers: np.ndarray
    feasible: np.ndarray
    nan: np.ndarray
    converged: np.ndarray
    outer_iterations: int
    inner_iterations: np.ndarray
    best: int
    history: list[History]
    wall_time_s: float
    extras: Any = None
    extras_initial: Any = None
    objective_initial: np.ndarray | None = None
    constraints_initial: np.ndarray | None = None


def _max_violation(g: jax.Array) -> jax.Array:
    return jnp.max(jnp.maximum(g, 0.0), initial=0.0, axis=-1)


def solve(
    evaluate: Callable[[jax.Array, Any], tuple[jax.Array, jax.Array]],
    lower: Sequence[float],
    upper: Sequence[float],
    x0: jax.Array,
    *,
    aux: Any = None,
    log_scale: Sequence[bool] | None = None,
    method: str = "lbfgs",
    max_outer: int = 20,
    max_inner: int | None = None,
    learning_rate: float = 0.05,
    grad_tol: float = 1e-7,
    max_linesearch_steps: int = 12,
    feasibility_tol: float = FEASIBILITY_TOL,
    objective_tol: float = 1e-7,
    rho0: float = 10.0,
    progress: Callable[[str], None] | None = None,
) -> SolveResult:
    """Minimise ``f(x)`` subject to ``g(x) <= 0`` and bounds, from several starts at once.

    Arguments:
        evaluate: ``evaluate(x, aux) -> (f (), g (m,))`` or ``(f, g, extras)`` for one design
            ``x`` (n,), pure jnp (jit-compiled once, vmapped over starts, differentiated in
            forward mode); ``extras`` (any PyTree) is returned for the starts and final designs.
        lower, upper: bounds, (n,), ``lower < upper``.
        x0: starts, (S, n) (or (n,) for one), inside the bounds.
        aux: per-start data passed to ``evaluate`` (a PyTree with leading axis S), or None.
        log_scale: (n,) bool, transform in log space (needs ``lower > 0``); default where
            ``lower > 0``.
        method: ``"lbfgs"`` (optax L-BFGS direction, Armijo backtracking) or ``"adam"``.
        max_outer: maximum augmented-Lagrangian (outer) iterations.
        max_inner: maximum inner optimiser steps per outer iteration (default 60 L-BFGS, 400 Adam).
        learning_rate: Adam step size in the transformed space.
        grad_tol: inner convergence, infinity norm of the gradient in ``z``.
        max_linesearch_steps: L-BFGS backtracking (Armijo) trials per step.
        feasibility_tol: the solver aims at ``g <= -feasibility_tol`` and counts a start as
            converged when it is within ``feasibility_tol`` of that, so a converged design has
            every ``g <= 0``.
        objective_tol: outer convergence, relative change of ``f`` between outer iterations.
        rho0: initial penalty parameter (the objective is scaled to about 1 at the starts).
        progress: called with one line per outer iteration.

    Returns:
        :class:`SolveResult`.

    Raises:
        ValueError: for bad bounds, starts outside them, or an unknown method.
    """
    t_start = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    if lower.ndim != 1 or lower.shape != upper.shape:
        raise ValueError(f"lower and upper must be (n,) arrays, got {lower.shape}, {upper.shape}")
    bad = ~(lower < upper)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"bounds must have lower < upper, got lower[{i}]={lower[i]!r}, upper[{i}]={upper[i]!r}"
        )
    log_scale = lower > 0 if log_scale is None else np.asarray(log_scale, dtype=bool)
    if np.any(log_scale & ~(lower > 0)):
        raise ValueError("log_scale needs lower > 0 for every log-scaled variable")
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if x0.shape[1] != lower.shape[0]:
        raise ValueError(f"x0 must be (S, {lower.shape[0]}), got {x0.shape}")
    if not np.all(np.isfinite(x0) & (x0 >= lower) & (x0 <= upper)):
        raise ValueError("every start x0 must be finite and inside the bounds")
    if max_outer < 1:
        raise ValueError(f"max_outer must be >= 1, got {max_outer!r}")
    if max_inner is None:
        max_inner = 60 if method == "lbfgs" else 400
    n_starts = x0.shape[0]

    lo, hi, ls = jnp.asarray(lower), jnp.asarray(upper), jnp.asarray(log_scale)

    evaluator = evaluate if isinstance(evaluate, Evaluator) else Evaluator(evaluate, evaluate)
    z0 = np.asarray(jax.vmap(lambda x: from_design(x, lo, hi, ls))(jnp.asarray(x0)))
    f0, g0, _, _, extras0 = evaluate_batch(evaluator, x0, aux)
    f0, g0 = np.asarray(f0, dtype=float), np.asarray(g0, dtype=float) + feasibility_tol
    m = g0.shape[-1]
    n = lower.shape[0]
    finite0 = np.isfinite(f0) & np.all(np.isfinite(g0), axis=-1)
    # Objective scale: about 1 at the starts, so rho and the tolerances mean the same everywhere.
    f_typical = float(np.median(np.abs(f0[finite0]))) if np.any(finite0) else 1.0
    scale = f_typical if f_typical > 0 else 1.0

    def model(z, lam, rho):
        """Augmented Lagrangian, its gradient in z, f and (shifted) g of a batch of z."""
        x, dx_dz = _design_and_slope(z, lower, upper, log_scale)
        f, g, jf, jg, _ = evaluate_batch(evaluator, x, aux)
        g = g + feasibility_tol  # aim inside: the returned design meets g <= 0 exactly
        value, grad = augmented_lagrangian(f, g, jf, jg, lam, rho, scale)
        return value, grad * dx_dz, f, g

    # The inner loop runs on the host: each step is one call of the compiled (vmapped) model and
    # one jit-compiled optax update. Keeping the model out of the optimiser's traced loops means
    # it is compiled once, not copied into every place a line search evaluates it (JAX calls
    # inside callbacks, the alternative, can deadlock on CPU).
    if method == "lbfgs":
        opt = optax.scale_by_lbfgs()  # optax's L-BFGS direction; backtracking Armijo below
    else:
        opt = optax.adam(learning_rate)
    opt_init = jax.jit(jax.vmap(opt.init))
    opt_update = jax.jit(jax.vmap(opt.update))
    select = jax.jit(
        lambda mask, new, old: jax.tree.map(
            lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b), new, old
        )
    )

    def finite(*arrays):
        return np.all(
            np.stack([np.all(np.isfinite(a.reshape(a.shape[0], -1)), axis=1) for a in arrays]),
            axis=0,
        )

    def outer_step(z, lam, rho, active):
        value, grad, f, g = model(z, lam, rho)
        running = active & finite(value, grad, f, g)
        nan = active & ~running
        state = opt_init(jnp.asarray(z))
        hf = np.full((n_starts, max_inner), np.nan)
        hg = np.full((n_starts, max_inner, m), np.nan)
        hx = np.full((n_starts, max_inner, n), np.nan)
        steps = np.zeros(n_starts, int)
        for k in range(max_inner):
            if not np.any(running):
                break
            upd, state_new = opt_update(jnp.asarray(grad), state, jnp.asarray(z))
            upd = np.asarray(upd)
            accepted = np.zeros(n_starts, bool)
            saw_finite = np.zeros(n_starts, bool)
            z_new, v_new, gr_new, f_new, g_new = z.copy(), value, grad, f, g
            if method == "lbfgs":
                d = -upd
                slope = np.sum(grad * d, axis=1)
                bad = ~(slope < 0)
                d[bad], slope[bad] = -grad[bad], -np.sum(grad[bad] ** 2, axis=1)
                # First trial: the full L-BFGS step, but at most 2 in z (the sigmoid's scale),
                # so that an early step cannot leap into a saturated corner of the transform.
                t = np.minimum(1.0, 2.0 / np.maximum(np.max(np.abs(d), axis=1), 1e-300))
                for _ in range(max_linesearch_steps):
                    trial = running & ~accepted
                    if not np.any(trial):
                        break
                    zt = np.where(trial[:, None], z + t[:, None] * d, z)
                    vt, gt, ft, ct = model(zt, lam, rho)
                    fin = finite(vt, gt, ft, ct)
                    saw_finite |= trial & fin
                    ok = trial & fin & (vt <= value + 1e-4 * t * slope)
                    z_new = np.where(ok[:, None], zt, z_new)
                    v_new, f_new = np.where(ok, vt, v_new), np.where(ok, ft, f_new)
                    gr_new = np.where(ok[:, None], gt, gr_new)
                    g_new = np.where(ok[:, None], ct, g_new)
                    accepted |= ok
                    t = np.where(trial & ~ok, 0.5 * t, t)
            else:
                zt = np.where(running[:, None], z + upd, z)
                vt, gt, ft, ct = model(zt, lam, rho)
                fin = finite(vt, gt, ft, ct)
                saw_finite |= running & fin
                accepted = running & fin
                z_new = np.where(accepted[:, None], zt, z)
                v_new, f_new = np.where(accepted, vt, value), np.where(accepted, ft, f)
                gr_new = np.where(accepted[:, None], gt, grad)
                g_new = np.where(accepted[:, None], ct, g)
            # A start whose every trial point was NaN is stopped and reported.
            nan |= running & ~accepted & ~saw_finite
            hf[accepted, k] = f_new[accepted]
            hg[accepted, k] = g_new[accepted]
            hx[accepted, k] = _design_and_slope(z_new[accepted], lower, upper, log_scale)[0]
            steps += accepted
            grad_small = np.max(np.abs(gr_new), axis=1, initial=0.0) <= grad_tol
            stalled = np.abs(value - v_new) <= 1e-13 * np.maximum(1.0, np.abs(v_new))
            if method == "adam":
                stalled[:] = False  # Adam's steps are small by design
            state = select(jnp.asarray(accepted), state_new, state)
            z, value, grad, f, g = z_new, v_new, gr_new, f_new, g_new
            running &= accepted & ~grad_small & ~stalled
        lam_new = np.where((active & ~nan)[:, None], np.maximum(lam + rho[:, None] * g, 0.0), lam)
        return z, f, g, lam_new, steps, nan, hf, hg, hx

    z = z0
    lam = np.zeros((n_starts, m))
    rho = np.full((n_starts,), float(rho0))
    active = np.ones(n_starts, bool)
    nan = ~finite0.copy()
    active &= ~nan
    converged = np.zeros(n_starts, bool)
    inner_total = np.zeros(n_starts, int)
    prev_viol = np.asarray(_max_violation(g0)) if m else np.zeros(n_starts)
    prev_f = f0.copy()
    f = f0.copy()
    g = np.asarray(g0)
    hist: list[list[tuple]] = [[] for _ in range(n_starts)]
    outer = 0
    for outer in range(1, max_outer + 1):
        z_new, f_new, g_new, lam_new, k, nan_step, hf, hg, hx = outer_step(z, lam, rho, active)
        f_new, g_new, k = np.asarray(f_new), np.asarray(g_new), np.asarray(k)
        nan_step = np.asarray(nan_step) & active
        step_ok = active & ~nan_step
        nan |= nan_step
        hf, hg, hx = np.asarray(hf), np.asarray(hg), np.asarray(hx)
        for s in np.flatnonzero(active):
            n_k = int(k[s])
            rows = np.isfinite(hf[s, :n_k])
            hist[s].append((hf[s, :n_k][rows], hg[s, :n_k][rows], hx[s, :n_k][rows], outer))
            inner_total[s] += n_k
        # Accept the new iterate where it is finite.
        z = np.where(step_ok[:, None], z_new, z)
        lam = np.where(step_ok[:, None], lam_new, lam)
        f = np.where(step_ok, f_new, f)
        g = np.where(step_ok[:, None], g_new, g)
        viol = np.max(np.maximum(g, 0.0), axis=1, initial=0.0)
        # Grow the penalty where the violation did not shrink enough.
        grow = step_ok & (viol > feasibility_tol) & (viol > 0.25 * prev_viol)
        rho = np.where(grow, np.minimum(rho * 10.0, 1e8), rho)
        rel = np.abs(f - prev_f) / np.maximum(np.abs(f), 1e-300)
        done = step_ok & (viol <= feasibility_tol) & (rel <= objective_tol)
        converged |= done
        active &= ~done & ~nan
        prev_viol = np.where(step_ok, viol, prev_viol)
        prev_f = np.where(step_ok, f, prev_f)
        if progress is not None:
            ok = ~nan
            feas = ok & (viol <= feasibility_tol)
            best = float(np.min(f[feas])) if np.any(feas) else float("nan")
            least = float(np.min(viol[ok], initial=np.inf))
            progress(
                f"[{time.perf_counter() - t_start:6.1f} s] outer {outer:2d}: "
                f"{int(np.sum(feas))}/{n_starts} starts feasible, "
                f"best objective {best:.6g}, least violation {least:.2e}, "
                f"{int(np.sum(active))} running"
            )
        if not np.any(active):
            break

    x = _design_and_slope(z, lower, upper, log_scale)[0]
    extras = evaluate_batch(evaluator, x, aux)[4]
    g = g - feasibility_tol  # back to the true constraint values
    g0 = g0 - feasibility_tol
    viol = np.max(np.maximum(g, 0.0), axis=1, initial=0.0)
    feasible = (viol <= 0.0) & ~nan
    if np.any(feasible):
        best = int(np.flatnonzero(feasible)[np.argmin(f[feasible])])
    elif np.any(~nan):
        cand = np.flatnonzero(~nan)
        best = int(cand[np.argmin(viol[cand])])
    else:
        best = -1
    histories = []
    for s in range(n_starts):
        parts = hist[s]
        if parts:
            histories.append(
                History(
                    objective=np.concatenate([p[0] for p in parts]),
                    constraints=np.concatenate([np.reshape(p[1], (len(p[0]), m)) for p in parts]),
                    x=np.concatenate([np.reshape(p[2], (len(p[0]), n)) for p in parts]),
                    outer=np.concatenate([np.full(len(p[0]), p[3]) for p in parts]),
                )
            )
        else:
            histories.append(
                History(np.zeros(0), np.zeros((0, m)), np.zeros((0, n)), np.zeros(0, int))
            )
    return SolveResult(
        x=x,
        objective=f,
        constraints=g,
        multipliers=np.asarray(lam),
        feasible=feasible,
        nan=nan,
        converged=converged,
        outer_iterations=outer,
        inner_iterations=inner_total,
        best=best,
        history=histories,
        wall_time_s=time.perf_counter() - t_start,
        extras=extras,
        extras_initial=extras0,
        objective_initial=f0,
        constraints_initial=g0,
    )


# -- design optimisation ---------------------------------------------------------------------------


def comfort_bands(a_w: float) -> tuple[str, ...]:
    """ISO 2631-1 Annex C comfort reactions whose range holds ``a_w`` (m/s^2); they overlap."""
    from ._comfort import comfort_band

    return comfort_band(a_w).all


def _to_python(value: Any) -> Any:
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else arr.tolist()


def metrics_summary(
    problem: DesignProblem, vehicle: Vehicle, metrics: Any = None
) -> dict[str, Any]:
    """Metrics of one vehicle in every scenario of ``problem``, as plain Python data.

    Arguments:
        problem, vehicle: the problem and a single vehicle.
        metrics: the vehicle's :func:`ride_jax.ride_metrics` per scenario, if already computed.

    Returns:
        ``{"objective": f, "max_constraint": max g, "scenarios": {label: {"comfort_J",
        "comfort_band", <RideMetrics fields>}}}``, the first scenario's entries repeated at the
        top level.
    """
    if metrics is None:
        metrics = problem.scenario_metrics(vehicle)
    objective, constraints = problem.evaluate_metrics(vehicle, metrics)
    scenarios: dict[str, Any] = {}
    for scen, m in zip(problem.scenarios, metrics, strict=True):
        j = float(comfort_value(m))
        entry: dict[str, Any] = {"comfort_J": j, "comfort_band": list(comfort_bands(j))}
        for field in dataclasses.fields(m):
            entry[field.name] = _to_python(getattr(m, field.name))
        scenarios[scen.label] = entry
    first = next(iter(scenarios.values()))
    return {
        "objective": float(objective),
        "max_constraint": float(np.max(np.asarray(constraints), initial=-np.inf)),
        **first,
        "scenarios": scenarios,
    }


@dataclasses.dataclass(frozen=True)
class OptimiseResult:
    """Result of :func:`optimise`.

    Attributes:
        problem: the :class:`~ride_jax.DesignProblem` solved.
        status: ``"feasible"`` or ``"infeasible"`` (no start met every constraint: ``x`` is then
            the least-violating design found).
        x, x_initial: design vectors (n_variables,), physical units; ``design`` /
            ``design_initial``: the same as ``{label: value}``.
        vehicle, vehicle_initial: the optimised and the starting vehicle.
        objective, objective_initial: objective values.
        constraint_values, constraint_values_initial: (n_constraints,) normalised (<= 0 feasible).
        active: names of constraints within ``ACTIVE_TOL`` of their limit.
        initial, final: :func:`metrics_summary` before and after (comfort bands included).
        iterations: outer iterations; inner_iterations: inner steps of the chosen start.
        n_starts, n_feasible_starts, n_nan_starts: start counts.
        converged: the chosen start met the outer convergence test.
        method: ``"lbfgs"`` or ``"adam"``; wall_time_s: seconds including compilation.
        history: :class:`History` of the chosen start; messages: warnings (NaN starts, ...).
    """

    problem: DesignProblem
    status: str
    x: np.ndarray
    x_initial: np.ndarray
    vehicle: Vehicle
    vehicle_initial: Vehicle
    objective: float
    objective_initial: float
    constraint_values: np.ndarray
    constraint_values_initial: np.ndarray
    active: tuple[str, ...]
    initial: dict[str, Any]
    final: dict[str, Any]
    iterations: int
    inner_iterations: int
    n_starts: int
    n_feasible_starts: int
    n_nan_starts: int
    converged: bool
    method: str
    wall_time_s: float
    history: History
    messages: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return self.status == "feasible"

    @property
    def design(self) -> dict[str, float]:
        return dict(zip(self.problem.variable_names, map(float, self.x), strict=True))

    @property
    def design_initial(self) -> dict[str, float]:
        return dict(zip(self.problem.variable_names, map(float, self.x_initial), strict=True))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``ride-jax optimise --json`` output)."""
        names = self.problem.constraint_names
        return {
            "feasible": self.feasible,
            "status": self.status,
            "objective": self.objective,
            "objective_initial": self.objective_initial,
            "design": self.design,
            "design_initial": self.design_initial,
            "initial": self.initial,
            "final": self.final,
            "constraints": dict(zip(names, map(float, self.constraint_values), strict=True)),
            "constraints_initial": dict(
                zip(names, map(float, self.constraint_values_initial), strict=True)
            ),
            "active_constraints": list(self.active),
            "iterations": self.iterations,
            "inner_iterations": self.inner_iterations,
            "starts": self.n_starts,
            "feasible_starts": self.n_feasible_starts,
            "nan_starts": self.n_nan_starts,
            "converged": self.converged,
            "method": self.method,
            "wall_time_s": self.wall_time_s,
            "messages": list(self.messages),
            "problem": self.problem.to_dict(),
            "history": self.history.to_dict(),
        }


def start_designs(problem: DesignProblem, starts: int, *, x0=None, seed: int = 0) -> np.ndarray:
    """``starts`` designs: ``x0`` (default the base vehicle's design) and random ones, uniform
    in the transformed (log or linear) box, 5 % away from the bounds. Shape (starts, n)."""
    if isinstance(starts, bool) or not isinstance(starts, int | np.integer) or starts < 1:
        raise ValueError(f"starts must be an integer >= 1, got {starts!r}")
    first = problem.initial_design() if x0 is None else problem.check_design(x0, name="x0")
    lo, hi, log = problem.lower, problem.upper, problem.log_scale
    a = np.where(log, np.log(np.where(log, lo, 1.0)), lo)
    b = np.where(log, np.log(np.where(log, hi, 1.0)), hi)
    u = np.random.default_rng(seed).uniform(0.05, 0.95, size=(starts - 1, lo.shape[0]))
    t = a + (b - a) * u
    rand = np.where(log, np.exp(t), t)
    return np.concatenate([first[None, :], rand])


def optimise(
    problem: DesignProblem,
    *,
    starts: int = 8,
    method: str = "lbfgs",
    x0: Any = None,
    seed: int = 0,
    max_outer: int = 20,
    max_inner: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> OptimiseResult:
    """Optimise a design problem: the best feasible design over several vmapped starts.

    Arguments:
        problem: the :class:`~ride_jax.DesignProblem`.
        starts: number of starts (the base vehicle's design, or ``x0``, and random ones).
        method: ``"lbfgs"`` (optax L-BFGS direction, Armijo backtracking) or ``"adam"``.
        x0: first start, (n_variables,), physical units, inside the bounds; default the base
            vehicle's design clipped into the bounds.
        seed: seed of the random starts.
        max_outer, max_inner: iteration limits (see :func:`solve`).
        progress: called with one line per outer iteration.

    Returns:
        :class:`OptimiseResult` (status ``"infeasible"`` with the least-violating design when no
        start meets every constraint).

    Raises:
        ValueError: for a bad method, ``starts`` or ``x0``.
        OptimisationNaNError: if every start produced NaN (nothing is returned).
    """
    if not isinstance(problem, DesignProblem):
        raise ValueError(f"problem must be a DesignProblem, got {type(problem).__name__}")
    t0 = time.perf_counter()
    xs = start_designs(problem, starts, x0=x0, seed=seed)
    sol = solve(
        problem_evaluator(problem),
        problem.lower,
        problem.upper,
        xs,
        log_scale=problem.log_scale,
        method=method,
        max_outer=max_outer,
        max_inner=max_inner,
        progress=progress,
    )
    n_nan = int(np.sum(sol.nan))
    if sol.best < 0:
        raise OptimisationNaNError(
            f"every one of the {starts} starts produced NaN in the objective, the constraints or "
            "their gradients; no design is returned (check the problem's bounds and vehicle)"
        )
    messages = []
    if n_nan:
        messages.append(f"{n_nan} of {starts} starts produced NaN and were discarded")
    b = sol.best
    feasible = bool(sol.feasible[b])
    if not feasible:
        worst = int(np.argmax(sol.constraints[b]))
        messages.append(
            "infeasible: no start met every constraint; the least-violating design is returned "
            f"(worst: {problem.constraint_names[worst]} = {sol.constraints[b, worst]:+.3g})"
        )
    x_init = xs[0]
    vehicle = problem.vehicle_from_design(jnp.asarray(sol.x[b]))
    vehicle_init = problem.vehicle_from_design(jnp.asarray(x_init))
    # Metrics come from the solver's own (compiled) evaluations: no second compile.
    pick = lambda tree, i: jax.tree.map(lambda leaf: leaf[i], tree)  # noqa: E731
    metrics_init, metrics_fin = pick(sol.extras_initial, 0), pick(sol.extras, b)
    f_init, g_init = sol.objective_initial[0], sol.constraints_initial[0]
    f_fin, g_fin = sol.objective[b], sol.constraints[b]
    active = tuple(
        n for n, gi in zip(problem.constraint_names, g_fin, strict=True) if abs(gi) <= ACTIVE_TOL
    )
    return OptimiseResult(
        problem=problem,
        status="feasible" if feasible else "infeasible",
        x=np.asarray(sol.x[b]),
        x_initial=np.asarray(x_init),
        vehicle=vehicle,
        vehicle_initial=vehicle_init,
        objective=float(f_fin),
        objective_initial=float(f_init),
        constraint_values=g_fin,
        constraint_values_initial=np.asarray(g_init),
        active=active,
        initial=metrics_summary(problem, vehicle_init, metrics_init),
        final=metrics_summary(problem, vehicle, metrics_fin),
        iterations=sol.outer_iterations,
        inner_iterations=int(sol.inner_iterations[b]),
        n_starts=int(xs.shape[0]),
        n_feasible_starts=int(np.sum(sol.feasible)),
        n_nan_starts=n_nan,
        converged=bool(sol.converged[b]),
        method=method,
        wall_time_s=time.perf_counter() - t0,
        history=sol.history[b],
        messages=tuple(messages),
    )


# -- Pareto fronts --------------------------------------------------------------------------------

PARETO_MEASURES = ("tyre_load", "susp_travel")


@dataclasses.dataclass(frozen=True)
class ParetoFront:
    """Comfort against road holding or suspension travel, from an epsilon-constraint sweep.

    Attributes:
        against: ``"tyre_load"`` (measure: largest r.m.s. dynamic tyre-load ratio over corners
            and scenarios) or ``"susp_travel"`` (largest r.m.s. suspension deflection, m).
        limit: (P,) epsilon imposed on the measure.
        comfort: (P,) optimal comfort objective J, m/s^2, at each limit.
        measure: (P,) the measure at that optimum.
        x: (P, n_variables) optimal designs; feasible: (P,) bool.
        wall_time_s: seconds including compilation.
    """

    against: str
    variable_names: tuple[str, ...]
    limit: np.ndarray
    comfort: np.ndarray
    measure: np.ndarray
    x: np.ndarray
    feasible: np.ndarray
    wall_time_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "against": self.against,
            "variable_names": list(self.variable_names),
            "limit": self.limit.tolist(),
            "comfort": self.comfort.tolist(),
            "measure": self.measure.tolist(),
            "x": self.x.tolist(),
            "feasible": self.feasible.tolist(),
            "wall_time_s": self.wall_time_s,
        }


def _measure(problem: DesignProblem, metrics, against: str) -> jax.Array:
    """(n_scenarios * 4,) per-corner values of the Pareto measure."""
    if against == "tyre_load":
        return jnp.concatenate([m.tyre_load_ratio for m in metrics])
    return jnp.concatenate([m.susp_defl_rms for m in metrics])


def optimise_pareto_front(
    problem: DesignProblem,
    *,
    against: str = "tyre_load",
    points: int = 10,
    starts: int = 3,
    method: str = "lbfgs",
    seed: int = 0,
    max_outer: int = 15,
    progress: Callable[[str], None] | None = None,
) -> ParetoFront:
    """Comfort J against road holding or suspension travel: minimise J subject to the problem's
    constraints and ``measure <= limit`` at every corner, for ``points`` limits between the
    smallest measure the problem allows and the measure at the comfort optimum, all limits and
    starts in one vmapped solve.

    Arguments:
        problem: a ``"comfort"`` :class:`~ride_jax.DesignProblem`.
        against: ``"tyre_load"`` or ``"susp_travel"``.
        points: number of limits (>= 2); starts: starts per limit.

    Returns:
        :class:`ParetoFront` (infeasible points are kept and flagged).

    Raises:
        ValueError: for an unknown ``against``, ``points < 2`` or a target-band problem.
    """
    if against not in PARETO_MEASURES:
        raise ValueError(f"against must be one of {', '.join(PARETO_MEASURES)}, got {against!r}")
    if isinstance(points, bool) or not isinstance(points, int) or points < 2:
        raise ValueError(f"points must be an integer >= 2, got {points!r}")
    if problem.objective_kind != "comfort":
        raise ValueError("optimise_pareto_front needs a problem with objective 'comfort'")
    t0 = time.perf_counter()
    xs = start_designs(problem, starts, seed=seed)

    # Ends of the front, in one solve: lane 0 minimises the measure, lane 1 the comfort J.
    def ends(x, lane):
        vehicle = problem.vehicle_from_design(x)
        metrics = problem.scenario_metrics(vehicle)
        f, g = problem.evaluate(vehicle)
        measure = _measure(problem, metrics, against)
        smooth = jnp.sqrt(jnp.mean(measure**2))
        return jnp.where(lane == 0, smooth, f), g

    lanes = np.repeat([0.0, 1.0], starts)
    sol = solve(
        Evaluator(ends, ("pareto ends", problem, against)),
        problem.lower,
        problem.upper,
        np.tile(xs, (2, 1)),
        aux=jnp.asarray(lanes),
        log_scale=problem.log_scale,
        method=method,
        max_outer=max_outer,
    )

    def measure_of(x):
        vehicle = problem.vehicle_from_design(jnp.asarray(x))
        return float(jnp.max(_measure(problem, problem.scenario_metrics(vehicle), against)))

    def best_of(lane):
        idx = np.flatnonzero(lanes == lane)
        ok = idx[sol.feasible[idx]]
        if ok.size == 0:
            return None
        return ok[np.argmin(sol.objective[ok])]

    i_min, i_comfort = best_of(0), best_of(1)
    if i_min is None or i_comfort is None:
        raise ValueError("optimise_pareto_front: the problem has no feasible design, no front")
    lo, hi = measure_of(sol.x[i_min]), measure_of(sol.x[i_comfort])
    if progress is not None:
        progress(f"front ends: measure {lo:.4g} (best road holding) .. {hi:.4g} (best comfort)")
    limits = np.linspace(lo * 1.002, hi, points)

    def with_limit(x, limit):
        vehicle = problem.vehicle_from_design(x)
        metrics = problem.scenario_metrics(vehicle)
        f, g = problem.evaluate(vehicle)
        extra = _measure(problem, metrics, against) / limit - 1.0
        return f, jnp.concatenate([g, extra])

    lane_limits = np.repeat(limits, starts)
    sweep = solve(
        Evaluator(with_limit, ("pareto sweep", problem, against)),
        problem.lower,
        problem.upper,
        np.tile(xs, (points, 1)),
        aux=jnp.asarray(lane_limits),
        log_scale=problem.log_scale,
        method=method,
        max_outer=max_outer,
        progress=progress,
    )
    comfort, measure, xbest, feasible = [], [], [], []
    for p in range(points):
        idx = np.arange(p * starts, (p + 1) * starts)
        ok = idx[sweep.feasible[idx]]
        pick = ok[np.argmin(sweep.objective[ok])] if ok.size else idx[0]
        comfort.append(sweep.objective[pick])
        measure.append(measure_of(sweep.x[pick]))
        xbest.append(sweep.x[pick])
        feasible.append(bool(ok.size))
    return ParetoFront(
        against=against,
        variable_names=problem.variable_names,
        limit=limits,
        comfort=np.asarray(comfort),
        measure=np.asarray(measure),
        x=np.asarray(xbest),
        feasible=np.asarray(feasible),
        wall_time_s=time.perf_counter() - t0,
    )
