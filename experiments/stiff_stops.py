"""Stiff bump stops: which integrator gives the right answer, and at what cost (issue 39 item 1).

An 8 cm x 0.5 m bump at 40 km/h (``--road bump:0.08:0.5 --speed-kmh 40``), the paper's vehicle
with bump stops 2 cm from static (``bump_stop_gap = 0.02``) of stiffness 1e7, 1e8 and 1e9 N/m,
1 s at the default 1 ms output step. Each option is compared with scipy's
``solve_ivp(method="Radau", rtol=1e-10)`` of the same equations (written out below with numpy
from ``ride_jax.matrices``, exact Jacobian, exact road) on seat acceleration, front-left
suspension deflection and tyre force (largest error over the run, as a fraction of the
reference's peak), with its time per design (a warm call) and its compile time (first call
minus a warm one):

- ``fixed_1``: Tsit5, one step per 1 ms sample (the library before issue 39);
- ``library``: ``ride_jax.simulate`` as it is now (Tsit5 substeps chosen from the stiffest
  element that can engage, ``h |lambda| <= 0.2``), one design and a batch of all three
  stiffnesses (one program, the stiffest design's substep count);
- ``tsit5_pid`` / ``kvaerno5_pid``: diffrax's adaptive explicit Tsit5 and implicit Kvaerno5
  with a PID controller (rtol 1e-6, atol 1e-9, steps clipped to the sample times), on the
  library's own force law and road samples (linear between samples).

    python experiments/stiff_stops.py [--json]

Also prints the error of the fixed-substep integrator against ``h |lambda|`` for each stiffness
(the calibration of ``STEP_RATE``).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

import ride_jax as rj  # noqa: E402

SPEED = 40 / 3.6
ROAD = rj.EventRoad(height=0.08, length=0.5, position=1.0)  # what bump:0.08:0.5 gives
DURATION, DT, GAP = 1.0, 1e-3, 0.02
STIFFNESSES = (1e7, 1e8, 1e9)
CHANNELS = ("seat_acc", "susp_defl_1", "tyre_force_1")


def vehicle(k_stop: float):
    return rj.paper_vehicle().replace(bump_stop_gap=GAP, bump_stop_k=k_stop)


def radau(k_stop: float):
    """solve_ivp Radau (rtol 1e-10, exact Jacobian) of the linear model plus four bump stops."""
    from scipy.integrate import solve_ivp

    v = vehicle(k_stop)
    mats = rj.matrices(rj.paper_vehicle())
    M = np.diag(np.asarray(mats.M))
    K, C, K_road = np.array(mats.K), np.array(mats.C), np.array(mats.K_road)
    lf, lr, b = float(v.l_front), float(v.l_rear), 0.5
    S = np.zeros((4, 10))  # suspension extension rows: bounce + x pitch + y roll - wheel
    for i, (x, y) in enumerate(zip([-lf, -lf, lr, lr], [-b, b, b, -b], strict=True)):
        S[i, 3], S[i, 4], S[i, 5], S[i, 6 + i] = 1.0, x, y, -1.0

    def road(t):
        u = np.zeros(4)
        for i, delay in enumerate([0.0, 0.0, lf + lr, lf + lr]):
            s = SPEED * t - ROAD.position - delay
            if 0.0 <= s <= ROAD.length:
                u[i] = ROAD.height * np.sin(np.pi * s / ROAD.length)
        return u

    def rhs(t, x):
        q, qd = x[:10], x[10:]
        f = -K @ q - C @ qd + K_road @ road(t)
        f += S.T @ (k_stop * np.maximum(-(S @ q) - GAP, 0.0))  # compression pushes apart
        return np.concatenate([qd, f / M])

    def jac(t, x):
        stiff = K.copy()
        for i, e in enumerate(S @ x[:10]):
            if -e > GAP:
                stiff += k_stop * np.outer(S[i], S[i])
        J = np.zeros((20, 20))
        J[:10, 10:] = np.eye(10)
        J[10:, :10], J[10:, 10:] = -stiff / M[:, None], -C / M[:, None]
        return J

    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    start = time.perf_counter()
    sol = solve_ivp(
        rhs, (0.0, t[-1]), np.zeros(20), method="Radau", jac=jac, t_eval=t, rtol=1e-10,
        atol=1e-12, max_step=2e-3,
    )  # fmt: skip
    seconds = time.perf_counter() - start
    assert sol.success
    X = sol.y.T
    acc = np.array([rhs(tk, xk)[10:] for tk, xk in zip(t, X, strict=True)])
    U = np.array([road(tk) for tk in t])
    k_t = float(np.asarray(v.k_tyre).ravel()[0])
    ref = {
        "seat_acc": acc[:, 2],
        "susp_defl_1": X[:, :10] @ S[0],
        "tyre_force_1": k_t * (U[:, 0] - X[:, 6]),
    }
    return ref, seconds


def errors(got, ref):
    return {
        c: float(np.max(np.abs(np.asarray(got[c]) - ref[c])) / np.max(np.abs(ref[c]))) for c in ref
    }


def timed(run):
    start = time.perf_counter()
    out = jax.block_until_ready(run())
    first = time.perf_counter() - start
    start = time.perf_counter()
    out = jax.block_until_ready(run())
    warm = time.perf_counter() - start
    return out, warm, first - warm


def library(v, max_step=None):
    from ride_jax._response.nonlinear import simulate_nonlinear  # max_step: not on rj.simulate

    extra = {} if max_step is None else {"max_step": max_step}

    def run():
        return simulate_nonlinear(
            v, ROAD, speed=SPEED, duration=DURATION, dt=DT, channels=CHANNELS, **extra
        )[1]

    return timed(run)


def adaptive(v, solver_name):
    """diffrax adaptive stepping on the library's force law (internal: to time a solver choice)."""
    solve = jax.jit(lambda: _adaptive_program(v, solver_name))
    (out, steps), warm, compile_s = timed(solve)
    return out, warm, compile_s, int(steps)


def adaptive_batch(batch):
    """diffrax adaptive Tsit5 over a vmapped batch (the while loop runs to the slowest design)."""

    def one(v):
        return _adaptive_program(v, "tsit5")

    run = jax.jit(jax.vmap(one))
    (out, steps), warm, compile_s = timed(lambda: run(batch))
    return out, warm, compile_s, [int(s) for s in np.asarray(steps)]


def _adaptive_program(v, solver_name):
    import diffrax

    from ride_jax._response import nonlinear as nl

    t = jnp.arange(int(round(DURATION / DT)) + 1) * DT
    rows = nl._corner_rows(v)
    U = rj.wheel_inputs(ROAD, v, speed=SPEED, t=t)
    road = diffrax.LinearInterpolation(ts=t, ys=U)

    def field(s, x, args):
        u, ud = road.evaluate(s), road.derivative(s)
        return jnp.concatenate([x[10:], nl._forces(v, rows, x, u, ud).qdd])

    solver = diffrax.Tsit5() if solver_name == "tsit5" else diffrax.Kvaerno5()
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field), solver, 0.0, DURATION, DT, jnp.zeros(20),
        saveat=diffrax.SaveAt(ts=t),
        stepsize_controller=diffrax.PIDController(rtol=1e-6, atol=1e-9, step_ts=t),
        max_steps=1_000_000,
    )  # fmt: skip
    x = sol.ys
    qdd = jax.vmap(lambda x, u, s: nl._forces(v, rows, x, u, road.derivative(s)).qdd)(x, U, t)
    out = {
        "seat_acc": qdd[:, 2],
        "susp_defl_1": x[:, :10] @ rows.susp[0],
        "tyre_force_1": v.k_tyre[0] * (U[:, 0] - x[:, 6]),
    }
    return out, sol.stats["num_steps"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--no-adaptive", action="store_true", help="skip the diffrax options")
    args = parser.parse_args()
    from ride_jax._response.nonlinear import STEP_RATE, _fastest_rate

    load_start = os.getloadavg()[0]
    result = {"cases": {}, "calibration": {}}
    refs = {}
    for k in STIFFNESSES:
        v = vehicle(k)
        ref, radau_s = radau(k)
        refs[k] = ref
        rate = float(_fastest_rate(jax.tree.map(lambda x: np.asarray(x)[None], v), np)[0])
        row = {"fastest_rate_per_s": rate, "radau_s": radau_s}
        got, warm, comp = library(v)
        row["library"] = dict(errors=errors(got, ref), seconds=warm, compile_s=comp)
        sub = max(1, int(np.ceil(DT * rate / STEP_RATE * (1 - 1e-12))))
        row["library"]["substeps"] = sub
        fixed = _fixed_substeps(v, 1)
        row["fixed_1"] = dict(errors=errors(fixed, ref))
        if not args.no_adaptive:
            for name in ("tsit5", "kvaerno5"):
                out, warm, comp, steps = adaptive(v, name)
                row[f"{name}_pid"] = dict(
                    errors=errors(out, ref), seconds=warm, compile_s=comp, steps=steps
                )
        result["cases"][f"{k:g}"] = row
        result["calibration"][f"{k:g}"] = {
            f"{DT * rate / s:.3f}": max(errors(_fixed_substeps(v, s), ref).values())
            for s in sorted(
                {max(1, sub // 4), max(1, sub // 2), max(1, (3 * sub) // 4), sub, 2 * sub}
            )
        }
    batch = jax.tree.map(
        lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *[vehicle(k) for k in STIFFNESSES]
    )
    got, warm, comp = library(batch)
    result["library_batch"] = dict(
        designs=len(STIFFNESSES),
        seconds_per_design=warm / len(STIFFNESSES),
        compile_s=comp,
        errors={
            f"{k:g}": errors({c: np.asarray(got[c])[i] for c in CHANNELS}, refs[k])
            for i, k in enumerate(STIFFNESSES)
        },
    )
    if not args.no_adaptive:
        out, warm, comp, steps = adaptive_batch(batch)
        result["tsit5_pid_batch"] = dict(
            designs=len(STIFFNESSES),
            seconds_per_design=warm / len(STIFFNESSES),
            compile_s=comp,
            steps=steps,
            errors={
                f"{k:g}": errors({c: np.asarray(out[c])[i] for c in CHANNELS}, refs[k])
                for i, k in enumerate(STIFFNESSES)
            },
        )
    result["load_average_start_end"] = [load_start, os.getloadavg()[0]]
    result["devices"] = [str(d) for d in jax.devices()]
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"load average {load_start:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    for k, row in result["cases"].items():
        print(
            f"k_stop {k} N/m: fastest rate {row['fastest_rate_per_s']:.0f} 1/s, "
            f"Radau {row['radau_s']:.1f} s"
        )
        for name in ("fixed_1", "library", "tsit5_pid", "kvaerno5_pid"):
            if name not in row:
                continue
            r = row[name]
            errs = ", ".join(f"{c} {e:.2e}" for c, e in r["errors"].items())
            cost = ""
            if "seconds" in r:
                cost = f"  {r['seconds'] * 1e3:7.1f} ms/design, compile {r['compile_s']:.1f} s"
            extra = f" ({r['substeps']} substeps)" if "substeps" in r else ""
            extra += f" ({r['steps']} steps)" if "steps" in r else ""
            print(f"  {name:<13}{extra:<16} {errs}{cost}")
        cal = result["calibration"][k]
        print(
            "  fixed substeps, worst error vs h|lambda|: "
            + ", ".join(f"{h}: {e:.2e}" for h, e in cal.items())
        )
    for key in ("library_batch", "tsit5_pid_batch"):
        if key not in result:
            continue
        b = result[key]
        print(
            f"{key} of {b['designs']} stiffnesses, one program: "
            f"{b['seconds_per_design'] * 1e3:.1f} ms/design, compile {b['compile_s']:.1f} s; "
            f"worst error {max(max(e.values()) for e in b['errors'].values()):.2e}"
        )


def _fixed_substeps(v, substeps: int):
    """Tsit5 at a fixed substep count whatever the design (the scheme, without the rate rule)."""
    from ride_jax._response import nonlinear as nl

    dt, n, flat, shape, grid, key, _ = nl._prepare(v, ROAD, SPEED, DURATION, DT, None, DT)
    index = tuple(nl.ALL_CHANNELS.index(c) for c in CHANNELS)
    # The resolution check NaNs a design past STEP_RATE: traced afresh with it off, to show
    # what it hides.
    saved = nl.STEP_RATE
    nl.STEP_RATE = np.inf
    try:
        run = jax.jit(
            nl._histories_jit.__wrapped__, static_argnames=("n", "index", "grid", "substeps")
        )
        _, Y, _ = run(flat, ROAD, key, SPEED, dt, n=n, index=index, grid=grid, substeps=substeps)
    finally:
        nl.STEP_RATE = saved
    return {c: np.asarray(Y[0, :, i]) for i, c in enumerate(CHANNELS)}


if __name__ == "__main__":
    main()
