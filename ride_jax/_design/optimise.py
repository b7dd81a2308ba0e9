"""Gradient design optimisation: bounded transform, augmented Lagrangian, optax inner solves.

How constraints are handled (so that a returned design is feasible, not a penalty compromise):

- **Bounds** by the bounded transform of :mod:`ride_jax._design.space` (:func:`to_design`): every
  iterate lies inside the bounds.
- **Inequality constraints** ``g(x) <= 0`` by the Powell-Hestenes-Rockafellar augmented Lagrangian
  ``L(z) = f(x) / f_0 + sum_i rho / 2 (max(0, g_i + lambda_i / rho)^2 - (lambda_i / rho)^2)``
  (:func:`lagrangian_value`, :func:`lagrangian_at`): an inner minimisation of ``L`` for fixed
  multipliers (:func:`inner_begin`, :func:`inner_step`: ``optax.lbfgs``'s direction with a
  backtracking Armijo line search, or ``optax.adam``), then the outer update
  (:func:`outer_update` on an :class:`ALState`) ``lambda_i <- max(0, lambda_i + rho g_i)``,
  ``rho`` times 10 (at most ``RHO_MAX``) whenever the violation did not fall by 4x. At
  convergence the multipliers are the KKT multipliers; the solver aims ``feasibility_tol`` inside
  the limits, so converged designs meet ``g <= 0``. A start whose violation stops falling at the
  largest penalty ends there (a problem with no feasible design, :func:`outer_update`).

Many starts run at once, and the whole optimisation of all of them is one compiled program: a
``lax.while_loop`` each of whose iterations evaluates the model once for every start (values and
forward-mode Jacobian, vmapped) at that start's next trial point, then moves each start's state
machine (line-search trial judged, step accepted, inner run ended, outer update). No host
callbacks inside (cf. jax-ml/jax#25861). The model is traced once, so the program compiles in
about the time of the model's Jacobian, and its inputs are values, so a repeated problem reuses
it. :func:`best_start` then picks the result on the host. A start whose first point is NaN is
reported and never chosen; a step to a non-finite point is never taken. The result is the best
feasible start, or, when no start is feasible, the least-violating one labelled ``"infeasible"``.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import _programs
from .._checks import as_jax_arrays, warn_if_float32
from .._vehicle.vehicle import Vehicle
from .problem import DesignProblem, comfort_value
from .space import from_design, to_design, unit_to_value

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

# The tolerances (FEASIBILITY_TOL, solve's grad_tol and objective_tol) are float64's: in float32
# the standard problem (jaxlib 0.12.1) took 42-66 s and 13 outer iterations to the same objective
# to five digits, against about 3 s and 5 in float64 (docs/model.md, "Precision"). The command
# line always runs in float64.
FLOAT32_WHY = (
    "its tolerances are set for float64: expect many more iterations (the standard problem: "
    "15-20 times as long)"
)


def _warn_if_float32() -> None:
    """:func:`ride_jax._checks.warn_if_float32` for the caller of a public optimiser entry point."""
    warn_if_float32("the optimiser", FLOAT32_WHY, stacklevel=4)


class OptimisationNaNError(FloatingPointError):
    """Every start of an optimisation produced NaN: there is no design to return."""


# -- the compiled model --------------------------------------------------------------------------


class Evaluator:
    """A model function ``evaluate(x, aux) -> (f, g[, extras])`` with an identity ``key``.

    Equal keys share one compiled program (``jax.jit`` caches on the key), so repeated runs of the
    same problem, the experiment's sweeps and the tests compile once per batch size.
    """

    def __init__(
        self, evaluate: Callable, key: Any, *, forward: bool = True, fingerprint: Any = None
    ):
        self.evaluate = evaluate
        self.key = key
        # JSON data that determines the model completely (None: unknown): lets a solve keep its
        # traced program on disk between processes (ride_jax._app.cache.exported_call).
        self.fingerprint = fingerprint
        # Forward-mode Jacobians are cheapest for a few variables; reverse mode where the model
        # cannot take a JVP (the nonlinear solver: diffrax's Runge-Kutta step is a custom_vjp).
        self.jacobian = jax.jacfwd if forward else jax.jacrev

    def __call__(self, x, aux):
        return self.evaluate(x, aux)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Evaluator) and self.key == other.key


# The stationary response's linear solve in the optimiser's program, by method (SOLVERS of
# ride_jax._response.frequency). A solve's wall time is its compilation plus its evaluations. L-BFGS
# converges in about a hundred evaluations of a few starts, so with an empty cache compilation
# dominates: LAPACK's LU compiles faster than the unrolled sparse elimination under
# vmap(jacfwd) (the standard problem's first run, trace to result: 10-14 s against 12-17 s) and
# runs 1-2 s longer at 8 starts (1.3-2.7 against 0.6-0.8 s, BENCHMARKS.md, 2026-12-18, twelfth
# session). Adam takes thousands of evaluations, each about 1.8 times as fast with the sparse
# elimination. One entry per METHODS.
SOLVER = {"lbfgs": "dense", "adam": "sparse"}


def problem_evaluator(problem: DesignProblem, method: str = "lbfgs") -> Evaluator:
    """Objective, constraints and per-scenario metrics of ``problem`` at a design vector, with
    the linear solve :data:`SOLVER` gives ``method``.

    Raises:
        ValueError: for an unknown method.
    """
    solver = _solver(method)

    def evaluate(x, _aux):
        return problem.evaluate_with_metrics(problem.vehicle_from_design(x), solver=solver)

    data = problem.fingerprint()
    fingerprint = None if data is None else ["problem", data, solver]
    return Evaluator(
        evaluate,
        ("problem", problem, solver),
        forward=problem.domain != "time",
        fingerprint=fingerprint,
    )


def _split(out):
    return out[0], out[1], (out[2] if len(out) > 2 else None)


@functools.partial(jax.jit, static_argnums=(0,))
def _parts_jit(evaluator: Evaluator, x: jax.Array, aux: Any):
    def parts(xi, ai):
        def values(xx):
            f, g, extras = _split(evaluator(xx, ai))
            return (f, g), (f, g, extras)

        (jf, jg), (f, g, extras) = evaluator.jacobian(values, has_aux=True)(xi)
        return f, g, jf, jg, extras

    return jax.vmap(parts)(x, aux)


@functools.partial(jax.jit, static_argnums=(0,))
def _values_jit(evaluator: Evaluator, x: jax.Array, aux: Any):
    return jax.vmap(lambda xi, ai: _split(evaluator(xi, ai)))(x, aux)


def _batched_aux(aux: Any, size: int):
    return as_jax_arrays(
        jax.tree.map(lambda leaf: np.broadcast_to(leaf, (size, *np.shape(leaf)[1:])), aux)
    )


def evaluate_batch(evaluator: Evaluator, x: Any, aux: Any = None):
    """``(f (B,), g (B, m), df/dx (B, n), dg/dx (B, m, n), extras)`` of designs ``x`` (B, n),
    as numpy arrays, from the model compiled once per evaluator and batch size."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    out = _parts_jit(evaluator, jnp.asarray(x), _batched_aux(aux, x.shape[0]))
    return jax.tree.map(np.asarray, out)


def evaluate_values(evaluator: Evaluator, x: Any, aux: Any = None):
    """``(f (B,), g (B, m), extras)`` of designs ``x`` (B, n), numpy, no derivatives."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    out = _values_jit(evaluator, jnp.asarray(x), _batched_aux(aux, x.shape[0]))
    return jax.tree.map(np.asarray, out)


# -- the augmented Lagrangian ---------------------------------------------------------------------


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


def lagrangian_value(
    f: jax.Array, g: jax.Array, lam: jax.Array, rho: jax.Array, scale
) -> jax.Array:
    """The augmented Lagrangian of one start (jnp; ``f`` (), ``g`` (m,), ``lam`` (m,), ``rho``
    ()), the function the inner minimiser differentiates."""
    shifted = jnp.maximum(g + lam / rho, 0.0)
    return f / scale + 0.5 * rho * jnp.sum(shifted**2 - (lam / rho) ** 2)


class ALState(NamedTuple):
    """Augmented-Lagrangian state of one start (jnp or numpy; a leading axis S when batched).

    ``lam`` (m,) multipliers; ``rho`` () penalty; ``prev_f``, ``prev_viol`` () objective and
    largest violation at the end of the previous outer iteration; ``outer`` () outer iterations
    done; ``stalls`` () consecutive outer iterations that ended infeasible at the largest
    penalty with the violation not falling (:func:`outer_update`); ``active``, ``nan``,
    ``converged`` () bool.
    """

    lam: Any
    rho: Any
    prev_f: Any
    prev_viol: Any
    outer: Any
    stalls: Any
    active: Any
    nan: Any
    converged: Any


# The largest penalty; an infeasible start whose violation fell by less than STALL_DECREASE in
# STALL_ITERATIONS consecutive outer iterations at that penalty stops (outer_update).
RHO_MAX = 1e8
STALL_DECREASE = 0.01
STALL_ITERATIONS = 2


def max_violation(g: Any) -> Any:
    """Largest positive part of the constraints over the last axis; 0 with no constraint."""
    if np.shape(g)[-1] == 0:
        return jnp.zeros(np.shape(g)[:-1]) if isinstance(g, jax.Array) else np.zeros(g.shape[:-1])
    xp = jnp if isinstance(g, jax.Array) else np
    return xp.max(xp.maximum(g, 0.0), axis=-1)


def initial_state(f0: Any, g0: Any, rho0: float) -> ALState:
    """The state of one start at its first point (a first point that is not finite: NaN)."""
    nan = ~(jnp.isfinite(f0) & jnp.all(jnp.isfinite(g0)))
    return ALState(
        lam=jnp.zeros_like(g0),
        rho=jnp.asarray(rho0, dtype=jnp.result_type(f0)),
        prev_f=jnp.asarray(f0),
        prev_viol=max_violation(jnp.asarray(g0)),
        outer=jnp.asarray(0),
        stalls=jnp.asarray(0),
        active=~nan,
        nan=nan,
        converged=jnp.asarray(False),
    )


def outer_update(
    state: ALState, f: Any, g: Any, *, feasibility_tol: float, objective_tol: float, max_outer: int
) -> ALState:
    """One outer iteration of one start after its inner minimisation ended at ``f``, ``g`` (m,).

    Multipliers ``lam <- max(0, lam + rho g)``; ``rho`` times 10 (at most 1e8) where the
    violation did not fall by 4x; the start converges when feasible within ``feasibility_tol``
    and ``f`` changed by at most ``objective_tol`` (relative), and stops after ``max_outer``
    outer iterations. An inactive start is returned unchanged.

    An infeasible start also stops when its violation fell by less than ``STALL_DECREASE``
    (relative) in each of ``STALL_ITERATIONS`` consecutive outer iterations run at the largest
    penalty ``RHO_MAX``: there the penalty outweighs the objective (scaled to about 1) by eight
    orders of magnitude, so the inner runs minimise the violation itself, and one that no longer
    falls has reached its least value (a problem without a feasible design). Such a start ends
    unconverged, as at ``max_outer``, after about 9 outer iterations from ``rho0 = 10`` instead
    of ``max_outer``.
    """
    g = jnp.asarray(g)
    lam = jnp.maximum(state.lam + state.rho * g, 0.0)
    viol = max_violation(g)
    grow = (viol > feasibility_tol) & (viol > 0.25 * state.prev_viol)
    rho = jnp.where(grow, jnp.minimum(state.rho * 10.0, RHO_MAX), state.rho)
    rel = jnp.abs(f - state.prev_f) / jnp.maximum(jnp.abs(f), 1e-300)
    done = (viol <= feasibility_tol) & (rel <= objective_tol)
    stalled = (
        (state.rho >= RHO_MAX)
        & (viol > feasibility_tol)
        & (viol > (1.0 - STALL_DECREASE) * state.prev_viol)
    )
    stalls = jnp.where(stalled, state.stalls + 1, 0)
    outer = state.outer + 1
    new = ALState(
        lam=lam,
        rho=rho,
        prev_f=jnp.asarray(f),
        prev_viol=viol,
        outer=outer,
        stalls=stalls,
        active=~done & (stalls < STALL_ITERATIONS) & (outer < max_outer),
        nan=state.nan,
        converged=state.converged | done,
    )
    return jax.tree.map(lambda a, b: jnp.where(state.active, a, b), new, state)


def best_start(f: np.ndarray, g: np.ndarray, nan: np.ndarray) -> int:
    """The chosen start: the feasible one (every ``g <= 0``, finite) with the least ``f``; else
    the least violating finite one; -1 when every start is NaN. Never a NaN start."""
    finite = ~nan & np.isfinite(f) & np.all(np.isfinite(g), axis=-1)
    viol = np.where(finite, max_violation(np.where(np.isfinite(g), g, np.inf)), np.inf)
    feasible = finite & (viol <= 0.0)
    if np.any(feasible):
        return int(np.flatnonzero(feasible)[np.argmin(f[feasible])])
    if np.any(finite):
        return int(np.argmin(viol))
    return -1


# -- the inner minimiser --------------------------------------------------------------------------

ARMIJO_C1 = 1e-4  # sufficient decrease of the backtracking line search


class Point(NamedTuple):
    """The model at one unconstrained point ``z`` (n,): objective ``f`` (), shifted constraints
    ``g`` (m,), their Jacobians in ``z``, ``jf`` (n,) and ``jg`` (m, n), and ``extras``."""

    z: jax.Array
    f: jax.Array
    g: jax.Array
    jf: jax.Array
    jg: jax.Array
    extras: Any

    @property
    def finite(self) -> jax.Array:
        leaves = (self.z, self.f, self.g, self.jf, self.jg)
        return functools.reduce(jnp.logical_and, [jnp.all(jnp.isfinite(a)) for a in leaves])


def lagrangian_at(point: Point, lam: jax.Array, rho: jax.Array, scale) -> tuple:
    """``(L, dL/dz)`` of the augmented Lagrangian at ``point`` (the chain rule through ``g``)."""
    shifted = jnp.maximum(point.g + lam / rho, 0.0)
    value = lagrangian_value(point.f, point.g, lam, rho, scale)
    return value, point.jf / scale + (rho * shifted) @ point.jg


class InnerState(NamedTuple):
    """The inner minimisation of one start: accepted point, ``L`` and ``grad`` there, the
    optax state, the proposed update ``step`` (n,), its fraction ``t`` (halved by each failed
    Armijo trial), ``trials`` at this step, ``steps`` accepted in this outer iteration."""

    point: Point
    value: jax.Array
    grad: jax.Array
    opt_state: Any
    step: jax.Array
    t: jax.Array
    trials: jax.Array
    steps: jax.Array


def _optimiser(method: str, learning_rate) -> optax.GradientTransformation:
    # optax's L-BFGS direction (no line search inside: ours below needs one model evaluation
    # per trial, so the model appears once in the compiled program; see solve's docstring).
    return optax.lbfgs(linesearch=None) if method == "lbfgs" else optax.adam(learning_rate)


def inner_begin(point: Point, al: ALState, scale, *, method: str, learning_rate) -> InnerState:
    """A new inner minimisation from ``point`` for the multipliers of ``al``: the first step."""
    opt = _optimiser(method, learning_rate)
    value, grad = lagrangian_at(point, al.lam, al.rho, scale)
    step, opt_state = opt.update(grad, opt.init(point.z), point.z)
    one = jnp.ones((), dtype=value.dtype)
    return InnerState(point, value, grad, opt_state, step, one, jnp.asarray(0), jnp.asarray(0))


def inner_step(
    inner: InnerState,
    trial: Point,
    al: ALState,
    scale,
    *,
    method: str,
    learning_rate,
    max_inner: int,
    grad_tol: float,
    max_linesearch_steps: int,
) -> tuple[InnerState, jax.Array, jax.Array]:
    """Judge the model at ``trial = z + t step``: accept it (Armijo sufficient decrease for
    L-BFGS, any finite point for Adam) and propose the next step, or halve ``t``.

    Returns:
        ``(inner, accepted, finished)``: the inner minimisation ends when the gradient is below
        ``grad_tol`` (infinity norm), after ``max_inner`` accepted steps, or when
        ``max_linesearch_steps`` trials found no acceptable point (never a non-finite one).
    """
    opt = _optimiser(method, learning_rate)
    value, grad = lagrangian_at(trial, al.lam, al.rho, scale)
    finite = trial.finite & jnp.isfinite(value)
    slope = jnp.vdot(inner.grad, inner.step)
    if method == "lbfgs":
        accept = finite & (value <= inner.value + ARMIJO_C1 * inner.t * slope)
        give_up = ~accept & (inner.trials + 1 >= max_linesearch_steps)
    else:
        accept, give_up = finite, ~finite
    step, opt_state = opt.update(grad, inner.opt_state, trial.z)
    if method == "lbfgs":
        # Not a descent direction (curvature lost to rounding): steepest descent instead.
        step = jnp.where(jnp.vdot(grad, step) < 0, step, -grad / jnp.maximum(1.0, _norm(grad)))
    steps = inner.steps + accept
    small = jnp.max(jnp.abs(grad), initial=0.0) <= grad_tol
    accepted = InnerState(trial, value, grad, opt_state, step, jnp.ones_like(inner.t), 0, steps)
    rejected = inner._replace(t=0.5 * inner.t, trials=inner.trials + 1)
    new = jax.tree.map(lambda a, b: jnp.where(accept, a, b), accepted, rejected)
    finished = give_up | (accept & (small | (steps >= max_inner)))
    return new, accept, finished


def _norm(v):
    return jnp.sqrt(jnp.sum(v**2))


def trial_point(inner: InnerState) -> jax.Array:
    """Where the model is evaluated next: ``z + t step``."""
    return inner.point.z + inner.t * inner.step


# -- the whole optimisation, one compiled program ------------------------------------------------


class _Carry(NamedTuple):
    """The state of :func:`_solve_program`'s loop, every start at once (leading axis S)."""

    it: jax.Array
    scale: jax.Array
    al: ALState
    inner: InnerState
    first: Point
    steps_total: jax.Array
    hist_f: jax.Array
    hist_g: jax.Array
    hist_z: jax.Array
    hist_outer: jax.Array


class _Loop(NamedTuple):
    """What every iteration of :func:`_solve_program`'s loop uses, fixed at trace time: the
    vmapped model ``evaluate(z, aux) -> Point``, the starts ``z0`` (S, n) in ``z``, and the
    vmapped inner and outer updates (``begin``, ``judge``, ``outer``)."""

    evaluate: Callable
    aux: Any
    z0: jax.Array
    rho0: Any
    begin: Callable
    judge: Callable
    outer: Callable
    rows: int
    scale: Any = None  # the objective's scale, or None: from these starts (the first iteration)


def _model_points(evaluator, lower, upper, log_scale, feasibility_tol) -> Callable:
    """The model at a batch of points ``z`` (S, n), jitted and vmapped: a :class:`Point` each,
    with values and (forward-mode, or the evaluator's) Jacobian in ``z``."""

    def point_at(z, a):
        def values(zz):
            f, g, extras = _split(evaluator(to_design(zz, lower, upper, log_scale), a))
            g = jnp.reshape(g, (-1,)) + feasibility_tol  # aim inside: g <= 0 exactly at the end
            return (f, g), (f, g, extras)

        (jf, jg), (f, g, extras) = evaluator.jacobian(values, has_aux=True)(z)
        return Point(z, f, g, jf, jg, extras)

    return jax.jit(jax.vmap(point_at))


def _nans(tree):
    """A PyTree of the shapes of ``tree`` filled with NaN (0 for integers and booleans)."""

    def fill(s):
        return jnp.full(s.shape, jnp.nan if jnp.issubdtype(s.dtype, jnp.inexact) else 0, s.dtype)

    return jax.tree.map(fill, tree)


def _initial_carry(loop: _Loop, shape: Point) -> _Carry:
    """The loop's state before its first iteration, from the model's output ``shape``: only the
    structure (the first iteration evaluates the starts and begins from them)."""
    blank = _nans(shape)
    n_starts, n = loop.z0.shape
    m = shape.g.shape[1]
    al0 = jax.vmap(lambda f, g: initial_state(f, g, loop.rho0))(blank.f, blank.g)
    scale0 = jnp.ones((), dtype=blank.f.dtype)
    return _Carry(
        it=jnp.asarray(0),
        scale=scale0,
        al=al0,
        inner=_nans(jax.eval_shape(loop.begin, blank, al0, scale0)),
        first=blank,
        steps_total=jnp.zeros(n_starts, int),
        hist_f=jnp.full((n_starts, loop.rows), jnp.nan),
        hist_g=jnp.full((n_starts, loop.rows, m), jnp.nan),
        hist_z=jnp.full((n_starts, loop.rows, n), jnp.nan),
        hist_outer=jnp.zeros((n_starts, loop.rows), int),
    )


def _objective_scale(point: Point, finite: jax.Array) -> jax.Array:
    """The objective's scale: the median ``|f|`` of the finite starts (1 if none or 0)."""
    typical = jnp.nanmedian(jnp.where(finite, jnp.abs(point.f), jnp.nan))
    return jnp.where(jnp.isfinite(typical) & (typical > 0), typical, 1.0)


def _loop_step(loop: _Loop, c: _Carry) -> _Carry:
    """One iteration of the loop: the model once at every start's next point, then each start's
    state machine (trial judged, step accepted, inner run ended and outer update)."""
    n_starts = loop.z0.shape[0]
    first = c.it == 0
    z = jnp.where(first, loop.z0, jax.vmap(trial_point)(c.inner))
    point = loop.evaluate(z, loop.aux)
    # The first iteration: the starts' scale and state (one code path with the later ones,
    # so the optimiser's update appears twice in the program, not three times).
    finite = jax.vmap(lambda p: p.finite)(point)
    scale0 = _objective_scale(point, finite) if loop.scale is None else loop.scale
    scale = jnp.where(first, scale0, c.scale)
    al_first = jax.vmap(lambda f, g: initial_state(f, g, loop.rho0))(point.f, point.g)
    al_first = al_first._replace(nan=~finite, active=finite)
    # Later iterations: judge the trial, then an outer update where an inner run ended.
    inner, accepted, finished = loop.judge(c.inner, point, c.al, scale)
    accepted = accepted & c.al.active & ~first
    finished = finished & c.al.active & ~first
    inner = jax.tree.map(lambda a, b: _where_rows(c.al.active, a, b), inner, c.inner)
    al = loop.outer(c.al, inner.point, finished)
    al = jax.tree.map(lambda a, b: jnp.where(first, a, b), al_first, al)
    base = jax.tree.map(lambda a, b: jnp.where(first, a, b), point, inner.point)
    restarted = loop.begin(base, al, scale)
    inner = jax.tree.map(lambda a, b: _where_rows(finished | first, a, b), restarted, inner)
    row = jnp.minimum(c.steps_total, loop.rows - 1)
    put = lambda h, v: h.at[jnp.arange(n_starts), row].set(  # noqa: E731
        _where_rows(accepted, v, h[jnp.arange(n_starts), row])
    )
    return c._replace(
        it=c.it + 1,
        scale=scale,
        al=al,
        inner=inner,
        first=jax.tree.map(lambda a, b: jnp.where(first, a, b), point, c.first),
        steps_total=c.steps_total + accepted,
        hist_f=put(c.hist_f, point.f),
        hist_g=put(c.hist_g, point.g),
        hist_z=put(c.hist_z, point.z),
        hist_outer=put(c.hist_outer, c.al.outer + 1),
    )


def _program_output(c: _Carry, lower, upper, log_scale, feasibility_tol) -> dict[str, Any]:
    """The loop's final state as :func:`solve` reads it: designs in physical units,
    constraints without the ``feasibility_tol`` shift."""
    to_x = jax.vmap(lambda z: to_design(z, lower, upper, log_scale))
    return dict(
        x=to_x(c.inner.point.z),
        f=c.inner.point.f,
        g=c.inner.point.g - feasibility_tol,
        extras=c.inner.point.extras,
        f0=c.first.f,
        g0=c.first.g - feasibility_tol,
        extras0=c.first.extras,
        lam=c.al.lam,
        nan=c.al.nan,
        converged=c.al.converged,
        outer=c.al.outer,
        steps=c.steps_total,
        hist_f=c.hist_f,
        hist_g=c.hist_g - feasibility_tol,
        hist_x=jax.vmap(to_x)(c.hist_z),
        hist_outer=c.hist_outer,
    )


@functools.partial(
    jax.jit,
    static_argnames=("evaluator", "method", "max_outer", "max_inner", "max_linesearch_steps"),
)
def _solve_program(
    x0,
    aux,
    lower,
    upper,
    log_scale,
    rho0,
    feasibility_tol,
    objective_tol,
    grad_tol,
    learning_rate,
    *,
    evaluator,
    method,
    max_outer,
    max_inner,
    max_linesearch_steps,
):
    """Every start's whole augmented-Lagrangian optimisation in one ``lax.while_loop``.

    Each iteration evaluates the model once for every start (values and forward-mode Jacobian,
    vmapped): the first iteration at the starts, later ones at each start's line-search trial
    (:func:`_loop_step`). The model is traced once, so the program compiles about as fast as the
    model's Jacobian.
    """
    # The model is traced once, by eval_shape, whose output shapes size the loop's carry; the
    # loop body calls the same jit, which finds that trace in jit's cache and adds one call to
    # the program (not the model's thousands of operations a second time).
    n_starts = x0.shape[0]
    size = start_chunk(n_starts)
    z_shape = jax.ShapeDtypeStruct((size, x0.shape[1]), jnp.result_type(float))
    evaluate = _model_points(evaluator, lower, upper, log_scale, feasibility_tol)
    chunk_aux = jax.tree.map(lambda a: a[:size], aux)
    shape = jax.eval_shape(evaluate, z_shape, chunk_aux)

    z0 = jax.vmap(lambda x: from_design(x, lower, upper, log_scale))(x0)
    opts = dict(method=method, learning_rate=learning_rate)
    step_opts = dict(
        **opts, max_inner=max_inner, grad_tol=grad_tol, max_linesearch_steps=max_linesearch_steps
    )

    def begin(point, al, scale):
        return jax.vmap(lambda p, s: inner_begin(p, s, scale, **opts))(point, al)

    def judge(inner, trial, al, scale):
        return jax.vmap(lambda i, p, s: inner_step(i, p, s, scale, **step_opts))(inner, trial, al)

    def outer(al, point, finished):
        upd = jax.vmap(
            lambda s, f, g: outer_update(
                s,
                f,
                g,
                feasibility_tol=feasibility_tol,
                objective_tol=objective_tol,
                max_outer=max_outer,
            )
        )(al, point.f, point.g)
        return jax.tree.map(lambda a, b: _where_rows(finished, a, b), upd, al)

    max_it = 1 + max_outer * max_inner * max_linesearch_steps

    def cond(c):
        return (c.it == 0) | ((c.it < max_it) & jnp.any(c.al.active))

    def run(z0, aux, scale=None):
        loop = _Loop(evaluate, aux, z0, rho0, begin, judge, outer, max_outer * max_inner, scale)
        step = functools.partial(_loop_step, loop)
        c = jax.lax.while_loop(cond, step, _initial_carry(loop, shape))
        return _program_output(c, lower, upper, log_scale, feasibility_tol)

    if size == n_starts:
        return run(z0, aux)
    # Chunks of starts, one after another, each to its own slowest start: a start that has
    # converged stops costing once its chunk ends (in one loop every start ran to the slowest's
    # iteration count). The objective's scale couples the starts: it is the median over every
    # start (as in one loop), from their first points, evaluated chunk by chunk with the loop's
    # own model program. The last chunk is filled up with copies of the last start.
    n_chunks = -(-n_starts // size)

    def fill(a):
        a = jnp.concatenate([a, jnp.repeat(a[-1:], n_chunks * size - n_starts, axis=0)])
        return a.reshape(n_chunks, size, *a.shape[1:])

    z_chunks, aux_chunks = fill(z0), jax.tree.map(fill, aux)
    first = jax.lax.map(lambda za: evaluate(*za), (z_chunks, aux_chunks))
    first = jax.tree.map(lambda a: a.reshape(-1, *a.shape[2:])[:n_starts], first)
    scale = _objective_scale(first, jax.vmap(lambda p: p.finite)(first))
    out = jax.lax.map(lambda za: run(*za, scale), (z_chunks, aux_chunks))
    return jax.tree.map(lambda a: a.reshape(-1, *a.shape[2:])[:n_starts], out)


# The most starts one loop of :func:`_solve_program` runs in lockstep; more run in chunks of this
# many, one chunk after another. A chunk runs to its slowest start, and a few starts take many
# times the typical iterations: with chunks of 8 instead of 32, `optimise --starts 64` ran 33-42
# against 70-76 s and `--starts 256` 136-156 against 294-298 s (the same optimum, bit for bit;
# 16: 62 and 217 s; 4: 29 and 129 s, but the default 8 starts would then run in two chunks;
# jax 0.9.2, 2 cores, 2026-12-25, experiments/benchmark_defaults.py).
START_CHUNK = 8


def start_chunk(n_starts: int) -> int:
    """Starts per chunk of :func:`_solve_program` for ``n_starts`` starts: all of them up to
    :data:`START_CHUNK`, else chunks of about equal size, at most :data:`START_CHUNK` each."""
    if n_starts <= START_CHUNK:
        return n_starts
    n_chunks = -(-n_starts // START_CHUNK)
    return -(-n_starts // n_chunks)


def _where_rows(mask, a, b):
    """``where(mask, a, b)`` with ``mask`` (S,) broadcast over the trailing axes."""
    return jnp.where(jnp.reshape(mask, mask.shape + (1,) * (a.ndim - mask.ndim)), a, b)


# -- the history ----------------------------------------------------------------------------------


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


def _history(out: dict[str, np.ndarray], s: int) -> History:
    k = int(out["steps"][s])
    return History(
        objective=out["hist_f"][s, :k],
        constraints=out["hist_g"][s, :k],
        x=out["hist_x"][s, :k],
        outer=out["hist_outer"][s, :k].astype(int),
    )


# -- the constrained solver ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SolveResult:
    """Outcome of :func:`solve` for every start.

    Attributes:
        x: (S, n) final designs, physical units.
        objective: (S,) objective values; constraints: (S, m).
        multipliers: (S, m) final Lagrange multipliers (of the normalised constraints, in units
            of the scaled objective).
        feasible: (S,) bool, every constraint <= 0 and finite (the solver aims at
            ``g <= -feasibility_tol`` so that converged designs meet the limits exactly).
        nan: (S,) bool, the start produced NaN (its x is the last finite iterate).
        converged: (S,) bool, outer convergence test met.
        outer_iterations: outer iterations run; inner_iterations: (S,) total inner steps.
        best: index of the chosen start (:func:`best_start`), -1 when every start is NaN.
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


def _check_method(method) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")


def _solver(method) -> str:
    """The frequency solve :data:`SOLVER` gives a valid ``method``; ValueError for another."""
    _check_method(method)
    return SOLVER[method]


def _check_solve_arguments(lower, upper, x0, log_scale, method, max_outer):
    _check_method(method)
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
    return lower, upper, x0, log_scale


def _evaluator_with_aux(evaluate: Callable, aux: Any, n_starts: int) -> tuple[Evaluator, Any]:
    """``evaluate`` as an :class:`Evaluator` of ``(x, aux)`` and the per-start ``aux`` (S, ...)
    it takes (zeros, ignored, where ``aux`` is None)."""
    evaluator = evaluate if isinstance(evaluate, Evaluator) else Evaluator(evaluate, evaluate)
    if aux is not None:
        return evaluator, _batched_aux(aux, n_starts)
    wrapped = Evaluator(
        lambda x, _a: evaluator(x, None),
        ("no aux", evaluator),
        forward=evaluator.jacobian is jax.jacfwd,
        fingerprint=(None if evaluator.fingerprint is None else ["no aux", evaluator.fingerprint]),
    )
    return wrapped, as_jax_arrays(np.zeros(n_starts))


def _solve_result(
    out: dict[str, np.ndarray], t_start: float, progress: Callable[[str], None] | None
) -> SolveResult:
    """The selection: :func:`_solve_program`'s output (as numpy) read into a
    :class:`SolveResult`, with the best start (:func:`best_start`) and a summary line."""
    n_starts = out["f"].shape[0]
    f = out["f"].astype(float)
    g = out["g"].astype(float).reshape(n_starts, -1)
    nan = out["nan"] | ~(np.isfinite(f) & np.all(np.isfinite(g), axis=-1))
    feasible = ~nan & (max_violation(g) <= 0.0)
    outer_iterations = int(np.max(out["outer"], initial=1))
    if progress is not None:
        best = float(np.min(f[feasible])) if np.any(feasible) else None
        progress(
            f"[{time.perf_counter() - t_start:6.1f} s] {outer_iterations} outer iterations: "
            f"{int(np.sum(feasible))}/{n_starts} starts feasible, "
            + (f"best objective {best:.6g}" if best is not None else "none feasible")
        )
    return SolveResult(
        x=out["x"],
        objective=f,
        constraints=g,
        multipliers=out["lam"],
        feasible=feasible,
        nan=nan,
        converged=out["converged"],
        outer_iterations=max(outer_iterations, 1),
        inner_iterations=out["steps"].astype(int),
        best=best_start(f, g, nan),
        history=[_history(out, s) for s in range(n_starts)],
        wall_time_s=time.perf_counter() - t_start,
        extras=out["extras"],
        extras_initial=out["extras0"],
        objective_initial=out["f0"].astype(float),
        constraints_initial=out["g0"].astype(float).reshape(n_starts, -1),
    )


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
    max_linesearch_steps: int = 15,
    feasibility_tol: float = FEASIBILITY_TOL,
    objective_tol: float = 1e-7,
    rho0: float = 10.0,
    progress: Callable[[str], None] | None = None,
    while_running: Callable[[], object] | None = None,
) -> SolveResult:
    """Minimise ``f(x)`` subject to ``g(x) <= 0`` and bounds, from several starts at once.

    The whole optimisation of every start is one compiled program (a ``lax.while_loop``, no
    host callbacks inside, cf. jax-ml/jax#25861) whose every iteration evaluates the model once
    for all starts, values and forward-mode Jacobian: at the starts first, then at each start's
    line-search trial (:func:`inner_step`), with :func:`outer_update` when an inner
    minimisation ends; :func:`best_start` picks the result. The model is traced once and the
    program's arguments (starts, bounds, tolerances) are values, not constants, so a repeated
    problem reuses the compiled program (and the persistent compilation cache) and its compile
    time is about the model Jacobian's. (optax's own line searches would put the model in the
    program several times: ``optax.lbfgs`` with ``scale_by_zoom_linesearch`` in a loop per
    outer iteration compiled for ~110 s on the standard problem against ~18 s here, and ~8 s since
    :func:`optimise` solves the model's frequency response by LAPACK's LU for L-BFGS,
    :data:`SOLVER`.)

    Arguments:
        evaluate: ``evaluate(x, aux) -> (f (), g (m,))`` or ``(f, g, extras)`` for one design
            ``x`` (n,), pure jnp (jit-compiled, vmapped over starts, differentiated in forward
            mode); ``extras`` (any PyTree) is returned for the starts and final designs.
        lower, upper: bounds, (n,), ``lower < upper``.
        x0: starts, (S, n) (or (n,) for one), inside the bounds.
        aux: per-start data passed to ``evaluate`` (a PyTree with leading axis S), or None.
        log_scale: (n,) bool, transform in log space (needs ``lower > 0``); default where
            ``lower > 0``.
        method: ``"lbfgs"`` (``optax.lbfgs`` direction, backtracking Armijo line search) or
            ``"adam"``.
        max_outer: maximum augmented-Lagrangian (outer) iterations.
        max_inner: maximum inner optimiser steps per outer iteration (default 60 L-BFGS, 400 Adam).
        learning_rate: Adam step size in the transformed space.
        grad_tol: inner convergence, infinity norm of the gradient in ``z``.
        max_linesearch_steps: line-search trials (step halvings) per L-BFGS step.
        feasibility_tol: the solver aims at ``g <= -feasibility_tol`` and counts a start as
            converged when it is within ``feasibility_tol`` of that, so a converged design has
            every ``g <= 0``.
        objective_tol: outer convergence, relative change of ``f`` between outer iterations.
        rho0: initial penalty parameter (the objective is scaled to about 1 at the starts).
        progress: called with a line when the program starts and with a summary line at the end
            (the optimisation runs as one program: there is nothing to report between its
            iterations).
        while_running: called once, with no arguments, when the program has been dispatched
            and before its result is read: work done there (importing, drawing, loading other
            programs) overlaps the optimisation, which runs in XLA's threads without the GIL.

    Returns:
        :class:`SolveResult`.

    Raises:
        ValueError: for bad bounds, starts outside them, or an unknown method.
    """
    t_start = time.perf_counter()
    lower, upper, x0, log_scale = _check_solve_arguments(
        lower, upper, x0, log_scale, method, max_outer
    )
    if max_inner is None:
        max_inner = 60 if method == "lbfgs" else 400
    n_starts = x0.shape[0]
    wrapped, aux_b = _evaluator_with_aux(evaluate, aux, n_starts)
    if progress is not None:
        # The whole optimisation is one program: nothing can be reported from inside it (a host
        # callback would keep it out of the persistent compilation cache), so say what is coming.
        progress(
            f"[{time.perf_counter() - t_start:6.1f} s] optimising {n_starts} starts of "
            f"{x0.shape[1]} variables as one compiled program (compiled on a problem's first "
            "run, then loaded from the compilation cache)..."
        )
    starts, low, high, logs = as_jax_arrays((x0, lower, upper, log_scale))
    args = (
        starts,
        aux_b,
        low,
        high,
        logs,
        float(rho0),
        float(feasibility_tol),
        float(objective_tol),
        float(grad_tol),
        float(learning_rate),
    )
    static = dict(
        method=method,
        max_outer=max_outer,
        max_inner=max_inner,
        max_linesearch_steps=max_linesearch_steps,
    )
    # Traced once per machine where the model is known by its data (a frequency-domain
    # problem): a repeated run loads the traced program instead of tracing the model again.
    fingerprint = None if wrapped.fingerprint is None else ["solve", wrapped.fingerprint, static]
    out = _programs.call(
        _solve_program, args, dict(static, evaluator=wrapped), fingerprint=fingerprint
    )
    if while_running is not None:
        # Dispatched, not finished: the caller's work runs beside the program here rather than
        # beside its loading, which holds the GIL (a warm `ride-jax optimise` on Python 3.13:
        # 4.90 against 5.46 s median with its figures' preparation in a background thread
        # started with the command; BENCHMARKS.md, 2026-12-18, eleventh session).
        while_running()
    return _solve_result(jax.tree.map(np.asarray, out), t_start, progress)


# -- design optimisation ---------------------------------------------------------------------------


def comfort_bands(a_w: float) -> tuple[str, ...]:
    """ISO 2631-1 Annex C comfort reactions whose range holds ``a_w`` (m/s^2); they overlap."""
    from .._comfort.metrics import comfort_band

    return comfort_band(a_w).all


def _to_python(value: Any) -> Any:
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else arr.tolist()


def metrics_summary(
    problem: DesignProblem,
    vehicle: Vehicle,
    metrics: Any = None,
    *,
    objective: Any = None,
    constraints: Any = None,
) -> dict[str, Any]:
    """Metrics of one vehicle in every scenario of ``problem``, as plain Python data.

    Arguments:
        problem, vehicle: the problem and a single vehicle.
        metrics: the vehicle's :func:`ride_jax.ride_metrics` per scenario, if already computed.
        objective, constraints: the problem's objective and constraints at ``vehicle``, if
            already computed (with ``metrics``: then nothing is evaluated again).

    Returns:
        ``{"objective": f, "max_constraint": max g, "scenarios": {label: {"comfort_J",
        "comfort_band", <RideMetrics fields>}}}``, the first scenario's entries repeated at the
        top level.
    """
    if metrics is None:
        objective, constraints, metrics = problem.evaluate_with_metrics(vehicle)
    elif objective is None or constraints is None:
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
        constraint_names: the names of ``constraint_values``' entries (the problem's
            :attr:`~ride_jax.DesignProblem.constraint_names`); active: those within
            ``ACTIVE_TOL`` of their limit.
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
    constraint_names: tuple[str, ...]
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
        names = self.constraint_names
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


# Starts run side by side in one program, each a whole optimisation with its own history: a few
# to a few hundred are what a global search uses; 4096 bounds the memory (about 1 GB of
# history) and the time before the run starts, not after it fails.
MAX_STARTS = 4096


def start_designs(problem: DesignProblem, starts: int, *, x0=None, seed: int = 0) -> np.ndarray:
    """``starts`` designs: ``x0`` (default the base vehicle's design) and random ones, uniform
    in the transformed (log or linear) box, 5 % away from the bounds. Shape (starts, n).

    Raises:
        ValueError: unless ``starts`` is an integer in [1, :data:`MAX_STARTS`].
    """
    if isinstance(starts, bool) or not isinstance(starts, int | np.integer) or starts < 1:
        raise ValueError(f"starts must be an integer >= 1, got {starts!r}")
    if starts > MAX_STARTS:
        raise ValueError(
            f"starts must be <= {MAX_STARTS} (each start is a whole optimisation run in one "
            f"program), got {starts!r}"
        )
    first = problem.initial_design() if x0 is None else problem.check_design(x0, name="x0")
    u = np.random.default_rng(seed).uniform(0.05, 0.95, size=(starts - 1, len(first)))
    rand = np.asarray(unit_to_value(u, problem.lower, problem.upper, problem.log_scale))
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
    while_running: Callable[[], object] | None = None,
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
        progress: called with a line when the (one-program) optimisation starts and with a
            summary line when it ends.
        while_running: called once while the optimisation runs (see :func:`solve`).

    Returns:
        :class:`OptimiseResult` (status ``"infeasible"`` with the least-violating design when no
        start meets every constraint).

    Raises:
        ValueError: for a bad method, ``starts`` or ``x0``.
        OptimisationNaNError: if every start produced NaN (nothing is returned).

    Warns:
        UserWarning: without ``jax_enable_x64`` (JAX's float32 default): the tolerances are set
            for float64, and the run takes far longer to meet them
            (``ride_jax._design.optimise.FLOAT32_WHY``).
    """
    if not isinstance(problem, DesignProblem):
        raise ValueError(f"problem must be a DesignProblem, got {type(problem).__name__}")
    _warn_if_float32()
    t0 = time.perf_counter()
    xs = start_designs(problem, starts, x0=x0, seed=seed)
    sol = solve(
        problem_evaluator(problem, method),
        problem.lower,
        problem.upper,
        xs,
        log_scale=problem.log_scale,
        method=method,
        max_outer=max_outer,
        max_inner=max_inner,
        progress=progress,
        while_running=while_running,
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
    # Metrics come from the solver's own (compiled) evaluations: no second compile, and the
    # constraints' names from their shapes.
    pick = lambda tree, i: jax.tree.map(lambda leaf: leaf[i], tree)  # noqa: E731
    metrics_init, metrics_fin = pick(sol.extras_initial, 0), pick(sol.extras, b)
    names = problem.constraint_names_of(metrics_fin)
    feasible = bool(sol.feasible[b])
    if not feasible:
        worst = int(np.argmax(sol.constraints[b]))
        messages.append(
            "infeasible: no start met every constraint; the least-violating design is returned "
            f"(worst: {names[worst]} = {sol.constraints[b, worst]:+.3g})"
        )
    x_init = xs[0]
    vehicle = problem.vehicle_from_design(sol.x[b])
    vehicle_init = problem.vehicle_from_design(x_init)
    f_init, g_init = sol.objective_initial[0], sol.constraints_initial[0]
    f_fin, g_fin = sol.objective[b], sol.constraints[b]
    active = tuple(n for n, gi in zip(names, g_fin, strict=True) if abs(gi) <= ACTIVE_TOL)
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
        constraint_names=names,
        active=active,
        initial=metrics_summary(
            problem, vehicle_init, metrics_init, objective=f_init, constraints=g_init
        ),
        final=metrics_summary(problem, vehicle, metrics_fin, objective=f_fin, constraints=g_fin),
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
    _warn_if_float32()
    solver = _solver(method)
    t0 = time.perf_counter()
    xs = start_designs(problem, starts, seed=seed)

    # Ends of the front, in one solve: lane 0 minimises the measure, lane 1 the comfort J.
    def ends(x, lane):
        f, g, metrics = problem.evaluate_with_metrics(problem.vehicle_from_design(x), solver=solver)
        measure = _measure(problem, metrics, against)
        smooth = jnp.sqrt(jnp.mean(measure**2))
        return jnp.where(lane == 0, smooth, f), g

    lanes = np.repeat([0.0, 1.0], starts)
    sol = solve(
        Evaluator(ends, ("pareto ends", problem, against, solver)),
        problem.lower,
        problem.upper,
        np.tile(xs, (2, 1)),
        aux=lanes,
        log_scale=problem.log_scale,
        method=method,
        max_outer=max_outer,
    )

    def measure_of(x):
        vehicle = problem.vehicle_from_design(x)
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
        f, g, metrics = problem.evaluate_with_metrics(problem.vehicle_from_design(x), solver=solver)
        extra = _measure(problem, metrics, against) / limit - 1.0
        return f, jnp.concatenate([g, extra])

    lane_limits = np.repeat(limits, starts)
    sweep = solve(
        Evaluator(with_limit, ("pareto sweep", problem, against, solver)),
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
