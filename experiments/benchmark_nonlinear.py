"""Nonlinear time-domain benchmark: designs/s of ride_jax's batched solver vs solve_ivp in a loop.

A bump (6 cm x 0.5 m) at 30 km/h with bump and rebound stops, tyre lift-off and asymmetric damper
tables; the designs vary the stop gaps and stiffnesses and the table forces (seeded uniform).
A second batch has near-rigid bump stops (1e7..1e9 N/m, log-uniform, 2 cm gap) on an 8 cm bump at
40 km/h: the library then takes Tsit5 substeps from the stiffest design (issue 39), so its
designs/s falls with the stiffness; before issue 39 it ran one step a sample and was wrong.
ride_jax runs the whole batch in one compiled, vmapped program (streaming metrics); scipy's
``solve_ivp`` integrates the same equations design by design (RK45 at rtol 1e-6, the cheapest
accurate scipy choice here, and Radau at rtol 1e-8 on fewer designs). Also measured on one design
against Radau at rtol 1e-10: the error and cost of the library's fixed Tsit5 steps on the sample
grid and of diffrax's adaptive Tsit5 and implicit Kvaerno5 with a PID controller.

    python experiments/benchmark_nonlinear.py [--batch 1024] [--loop 8] [--json]

Prints the machine's load average at the start and end (the ratio is measured in one run, so
load slows both sides, but not necessarily equally).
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

SPEED = 30 / 3.6
ROAD = rj.EventRoad(height=0.06, length=0.5, position=1.0)
DURATION, DT = 1.0, 1e-3
TABLE_V = np.array([-1.0, -0.3, 0.0, 0.3, 1.0])
TABLE_F = np.array([-500.0, -200.0, 0.0, 600.0, 1200.0])
CHANNELS = ("seat_acc", "susp_defl_1", "tyre_force_1", "bump_stop_force_1", "lift_off_1")


def designs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    u = rng.uniform(size=(n, 4))
    gap_b = 0.015 + 0.015 * u[:, 0]
    k_b = 1e5 + 1e5 * u[:, 1]
    gap_r = 0.025 + 0.015 * u[:, 2]
    scale = 0.7 + 0.6 * u[:, 3]
    base = rj.paper_vehicle().replace(
        bump_stop_gap=0.02,
        bump_stop_k=1.5e5,
        rebound_stop_gap=0.03,
        rebound_stop_k=1.5e5,
        tyre_lift_off=True,
        damper_front_velocity=TABLE_V,
        damper_front_force=TABLE_F,
        damper_rear_velocity=TABLE_V,
        damper_rear_force=TABLE_F,
    )
    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), base)
    col = lambda a: jnp.broadcast_to(jnp.asarray(a)[:, None], (n, 4))  # noqa: E731
    forces = jnp.asarray(scale[:, None] * TABLE_F[None, :])
    leaves = dict(
        bump_stop_gap=col(gap_b),
        bump_stop_k=col(k_b),
        rebound_stop_gap=col(gap_r),
        damper_front_force=forces,
        damper_rear_force=forces,
    )
    batch = batch.replace(**leaves)
    return batch, [dict(gb=gap_b[i], kb=k_b[i], gr=gap_r[i], s=scale[i]) for i in range(n)]


STIFF_ROAD = rj.EventRoad(height=0.08, length=0.5, position=1.0)  # bump:0.08:0.5
STIFF_SPEED = 40 / 3.6


def stiff_designs(n: int, seed: int = 0):
    """Near-rigid bump stops, 1e7..1e9 N/m log-uniform, 2 cm from static (issue 39)."""
    k = 10.0 ** np.random.default_rng(seed).uniform(7.0, 9.0, size=n)
    base = rj.paper_vehicle().replace(bump_stop_gap=0.02, bump_stop_k=1e8)
    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *jnp.shape(x))), base)
    return batch.replace(bump_stop_k=jnp.broadcast_to(jnp.asarray(k)[:, None], (n, 4)))


def time_stiff(batch):
    """Designs/s of a batch with near-rigid stops (one program: the stiffest sets the substeps)."""
    run = lambda: rj.simulate_metrics(  # noqa: E731
        batch, STIFF_ROAD, speed=STIFF_SPEED, duration=DURATION, dt=DT, channels=CHANNELS
    )
    start = time.perf_counter()
    jax.block_until_ready(run())
    first = time.perf_counter() - start
    start = time.perf_counter()
    metrics = jax.block_until_ready(run())
    n = batch.m_sprung.shape[0]
    finite = int(np.sum(np.isfinite(np.asarray(metrics.rms["seat_acc"]))))
    return n / (time.perf_counter() - start), first, finite


def scipy_rhs(d):
    """The equations written out with numpy (as tests/test_nonlinear.py), for solve_ivp."""
    v = rj.paper_vehicle()
    mats = rj.matrices(v.replace(c_susp=0.0))
    M = np.diag(np.asarray(mats.M))
    K, C = np.array(mats.K), np.array(mats.C)
    k_t = np.asarray(v.k_tyre)
    for i in range(4):
        K[6 + i, 6 + i] -= k_t[i]
    static = np.asarray(rj.static_equilibrium(v).tyre_load)
    lf, lr, b = float(v.l_front), float(v.l_rear), 0.5
    S = np.zeros((4, 10))
    for i, (x, y) in enumerate(zip([-lf, -lf, lr, lr], [-b, b, b, -b], strict=True)):
        S[i, 3], S[i, 4], S[i, 5], S[i, 6 + i] = 1.0, x, y, -1.0
    ft = d["s"] * TABLE_F
    lo, hi = (ft[1] - ft[0]) / 0.7, (ft[-1] - ft[-2]) / 0.7

    def rhs(t, x):
        q, qd = x[:10], x[10:]
        u = np.zeros(4)
        for i, delay in enumerate([0.0, 0.0, lf + lr, lf + lr]):
            s = SPEED * t - ROAD.position - delay
            if 0.0 <= s <= ROAD.length:
                u[i] = ROAD.height * np.sin(np.pi * s / ROAD.length)
        f = -K @ q - C @ qd
        e, ed = S @ q, S @ qd
        damper = (
            np.interp(ed, TABLE_V, ft) + np.minimum(ed + 1, 0) * lo + np.maximum(ed - 1, 0) * hi
        )
        tension = (
            damper + 1.5e5 * np.maximum(e - d["gr"], 0) - d["kb"] * np.maximum(-e - d["gb"], 0)
        )
        f -= S.T @ tension
        f[6:10] += np.maximum(k_t * (u - q[6:10]), -static)
        return np.concatenate([qd, f / M])

    return rhs


def time_scipy(ds, method, rtol):
    from scipy.integrate import solve_ivp

    t_eval = np.arange(int(round(DURATION / DT)) + 1) * DT
    start = time.perf_counter()
    for d in ds:
        sol = solve_ivp(
            scipy_rhs(d),
            (0, DURATION),
            np.zeros(20),
            method=method,
            t_eval=t_eval,
            rtol=rtol,
            atol=rtol * 1e-2,
            max_step=2e-3,
        )
        assert sol.success
    return len(ds) / (time.perf_counter() - start), sol


def time_ride_jax(batch):
    run = lambda: rj.simulate_metrics(  # noqa: E731
        batch, ROAD, speed=SPEED, duration=DURATION, dt=DT, channels=CHANNELS
    )
    start = time.perf_counter()
    jax.block_until_ready(run())
    first = time.perf_counter() - start
    times = []
    for _ in range(2):
        start = time.perf_counter()
        jax.block_until_ready(run())
        times.append(time.perf_counter() - start)
    n = batch.m_sprung.shape[0]
    return n / min(times), first


def solver_comparison():
    """One design: error vs Radau (rtol 1e-10) and time of three diffrax set-ups."""
    import diffrax
    from scipy.integrate import solve_ivp

    from ride_jax._response import nonlinear as nl  # the internal force law, to time solver choices

    batch, ds = designs(1)
    v = jax.tree.map(lambda x: x[0], batch)
    t_eval = np.arange(int(round(DURATION / DT)) + 1) * DT
    ref = solve_ivp(
        scipy_rhs(ds[0]),
        (0, DURATION),
        np.zeros(20),
        method="Radau",
        t_eval=t_eval,
        rtol=1e-10,
        atol=1e-12,
        max_step=2e-3,
    ).y.T
    peak = np.max(np.abs(ref[:, :10] @ np.eye(10)[3]))  # bounce peak, m
    rows = nl._corner_rows(v)
    U = rj.wheel_inputs(ROAD, v, speed=SPEED, t=jnp.asarray(t_eval))
    road = diffrax.LinearInterpolation(ts=jnp.asarray(t_eval), ys=U)

    def field(t, x, args):
        u = road.evaluate(t)
        ud = road.derivative(t)
        return jnp.concatenate([x[10:], nl._forces(v, rows, x, u, ud).qdd])

    out = {}
    for name, solver, ctrl in (
        (
            "tsit5_pid",
            diffrax.Tsit5(),
            diffrax.PIDController(rtol=1e-8, atol=1e-10, step_ts=jnp.asarray(t_eval)),
        ),
        (
            "kvaerno5_pid",
            diffrax.Kvaerno5(),
            diffrax.PIDController(rtol=1e-8, atol=1e-10, step_ts=jnp.asarray(t_eval)),
        ),
    ):
        solve = jax.jit(
            lambda s=solver, c=ctrl: diffrax.diffeqsolve(
                diffrax.ODETerm(field),
                s,
                0.0,
                DURATION,
                DT,
                jnp.zeros(20),
                saveat=diffrax.SaveAt(ts=jnp.asarray(t_eval)),
                stepsize_controller=c,
                max_steps=200_000,
            )
        )
        sol = solve()
        jax.block_until_ready(sol.ys)
        start = time.perf_counter()
        sol = solve()
        jax.block_until_ready(sol.ys)
        elapsed = time.perf_counter() - start
        err = np.max(np.abs(np.asarray(sol.ys)[:, 3] - ref[:, 3])) / peak
        out[name] = dict(seconds=elapsed, steps=int(sol.stats["num_steps"]), bounce_error=err)
    start = time.perf_counter()
    r = rj.simulate(v, ROAD, speed=SPEED, duration=DURATION, dt=DT, channels=("bounce",))
    jax.block_until_ready(r["bounce"])
    start = time.perf_counter()
    r = rj.simulate(v, ROAD, speed=SPEED, duration=DURATION, dt=DT, channels=("bounce",))
    jax.block_until_ready(r["bounce"])
    out["tsit5_fixed_grid"] = dict(
        seconds=time.perf_counter() - start,
        steps=len(t_eval) - 1,
        bounce_error=float(np.max(np.abs(np.asarray(r["bounce"]) - ref[:, 3])) / peak),
    )
    # Convergence in the sample step: the road is held first-order between samples (its
    # velocity constant on each step), so the error should fall as dt^2.
    fine = np.arange(int(round(DURATION / 2.5e-4)) + 1) * 2.5e-4
    ref_fine = solve_ivp(
        scipy_rhs(ds[0]),
        (0, DURATION),
        np.zeros(20),
        method="Radau",
        t_eval=fine,
        rtol=1e-10,
        atol=1e-12,
        max_step=2e-3,
    ).y.T[:, 3]
    order = {}
    for dt in (2e-3, 1e-3, 5e-4):
        every = int(round(dt / 2.5e-4))
        r = rj.simulate(v, ROAD, speed=SPEED, duration=DURATION, dt=dt, channels=("bounce",))
        err = np.max(np.abs(np.asarray(r["bounce"]) - ref_fine[::every])) / peak
        order[f"{dt:g}"] = float(err)
    out["fixed_grid_error_vs_dt"] = order
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--loop", type=int, default=8, help="designs for the solve_ivp loop")
    parser.add_argument("--stiff-batch", type=int, default=64, help="designs with 1e7-1e9 stops")
    parser.add_argument("--no-compare", action="store_true", help="skip the solver comparison")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    batch, ds = designs(args.batch)
    rate, first = time_ride_jax(batch)
    stiff_rate, stiff_first, stiff_finite = time_stiff(stiff_designs(args.stiff_batch))
    rk45, _ = time_scipy(ds[: args.loop], "RK45", 1e-6)
    radau, _ = time_scipy(ds[: max(1, args.loop // 4)], "Radau", 1e-8)
    result = {
        "batch": args.batch,
        "duration_s": DURATION,
        "dt_s": DT,
        "ride_jax_designs_per_s": rate,
        "ride_jax_first_call_s": first,
        "stiff_batch": args.stiff_batch,
        "stiff_designs_per_s": stiff_rate,
        "stiff_first_call_s": stiff_first,
        "stiff_finite_designs": stiff_finite,
        "solve_ivp_rk45_designs_per_s": rk45,
        "solve_ivp_radau_designs_per_s": radau,
        "ratio_vs_rk45": rate / rk45,
        "ratio_vs_radau": rate / radau,
        "devices": [str(d) for d in jax.devices()],
        "cpu_count": os.cpu_count(),
    }
    if not args.no_compare:
        result["solvers"] = solver_comparison()
    result["load_average_start_end"] = [load_start, os.getloadavg()[0]]
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"load average {load_start:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs\n"
        f"ride_jax: {rate:.1f} designs/s (batch {args.batch}, {DURATION:g} s at dt {DT:g} s; "
        f"first call {first:.1f} s incl. compile)\nsolve_ivp RK45 loop: {rk45:.2f} designs/s "
        f"-> ratio {rate / rk45:.0f}x; Radau: {radau:.2f} designs/s -> {rate / radau:.0f}x\n"
        f"stiff stops (1e7-1e9 N/m, 8 cm bump at 40 km/h): {stiff_rate:.1f} designs/s (batch "
        f"{args.stiff_batch}, first call {stiff_first:.1f} s, {stiff_finite} finite)"
    )
    for name, row in result.get("solvers", {}).items():
        if name == "fixed_grid_error_vs_dt":
            print(
                "  fixed grid, bounce error of peak vs dt: "
                + ", ".join(f"dt {k} s: {e:.2e}" for k, e in row.items())
            )
            continue
        print(
            f"  {name:<18} {row['seconds'] * 1e3:8.1f} ms  {row['steps']:6d} steps  "
            f"bounce error {row['bounce_error']:.2e} of peak"
        )


if __name__ == "__main__":
    main()
