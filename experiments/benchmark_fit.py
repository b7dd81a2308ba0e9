"""Time rj.fit (one compiled Levenberg-Marquardt program) against scipy.optimize.least_squares.

Both minimise the same residuals: ride_jax's simulator on the same wheel inputs, each channel
divided by its measured r.m.s., in the same bounded log coordinates z, from the same start.
scipy gets the residual and its Jacobian (forward mode) as two jitted functions called from its
own loop, the usual way to hand a JAX model to scipy; rj.fit runs solver, Jacobian and
standard errors as one program. Printed: compile and warm solve times, the ratio, and the
largest relative difference between the two sets of estimates.

    .venv/bin/python experiments/benchmark_fit.py [--duration 6] [--dt 0.005] [--repeats 3]

Uses ride_jax._design.fit's private residual (the only way to hand scipy the same function).
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

import ride_jax as rj
from ride_jax._design import fit as _fit
from ride_jax._design.space import from_design, parameters, to_design

jax.config.update("jax_enable_x64", True)

VARY = (
    "k_susp_front=5000:60000",
    "k_susp_rear=5000:60000",
    "c_susp_front=50:2000",
    "c_susp_rear=50:2000",
)
CHANNELS = ("seat_acc", "bounce_acc", "pitch_acc", "roll_acc")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    car = rj.paper_vehicle()
    truth = car.replace(
        k_susp=[18000.0, 18000.0, 12750.0, 12750.0], c_susp=[160.0, 160.0, 250.0, 250.0]
    )
    road, speed = rj.iso8608_road("B"), 15.0
    key = jax.random.key(0)
    resp = rj.simulate(
        truth, road, speed=speed, duration=args.duration, dt=args.dt, key=key, channels=CHANNELS
    )
    t, U = np.asarray(resp.t), np.asarray(resp.road)
    rng = np.random.default_rng(0)
    measured = {}
    for c in CHANNELS:
        y = np.asarray(resp[c])
        measured[c] = y + 0.03 * np.sqrt(np.mean(y**2)) * rng.standard_normal(y.shape)
    n, d = t.size, len(VARY)
    print(f"{n} samples x {len(CHANNELS)} channels, {d} parameters")

    # --- rj.fit: one program
    t0 = time.perf_counter()
    res = rj.fit(measured, VARY, t=t, wheel_inputs=U, vehicle=car)
    cold_fit = time.perf_counter() - t0
    warm = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        res = rj.fit(measured, VARY, t=t, wheel_inputs=U, vehicle=car)
        warm.append(time.perf_counter() - t0)
    warm_fit = min(warm)

    # --- scipy.optimize.least_squares on the same residual and Jacobian
    params = parameters(VARY)
    problem = _fit._Problem(params, CHANNELS)  # a linear car: no substeps
    Y = np.stack([measured[c] for c in CHANNELS], axis=1)
    Uh, Ud = _fit._inputs(car, None, U, None, None, n, args.dt)
    lower = jnp.array([p.lower for p in params])
    upper = jnp.array([p.upper for p in params])
    log = jnp.array([p.log for p in params])
    data = {
        "U": jnp.asarray(Uh),
        "Ud": jnp.asarray(Ud),
        "Y": jnp.asarray(Y),
        "weights": jnp.asarray(1.0 / np.sqrt(np.mean(Y**2, axis=0))),
        "mask": jnp.ones(n),
        "dt": jnp.asarray(args.dt),
    }

    def rz(z):
        return _fit._residual_p(problem, car, to_design(z, lower, upper, log), data)

    fun, jac = jax.jit(rz), jax.jit(jax.jacfwd(rz))
    start = np.array([15000.0, 15000.0, 200.0, 200.0])
    z0 = np.asarray(from_design(jnp.asarray(start), lower, upper, log))
    t0 = time.perf_counter()
    fun(z0).block_until_ready()
    jac(z0).block_until_ready()
    cold_scipy = time.perf_counter() - t0

    def solve():
        return scipy.optimize.least_squares(
            lambda z: np.asarray(fun(z)),
            z0,
            jac=lambda z: np.asarray(jac(z)),
            method="lm",
            xtol=1e-10,
            ftol=1e-12,
        )

    warm = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        sol = solve()
        warm.append(time.perf_counter() - t0)
    warm_scipy = min(warm)
    p_scipy = np.asarray(to_design(jnp.asarray(sol.x), lower, upper, log))
    p_fit = np.array([res.estimates[p.name] for p in params])
    diff = float(np.max(np.abs(p_fit / p_scipy - 1)))

    print(
        f"rj.fit        compile+solve {cold_fit:7.2f} s, solve {warm_fit:7.3f} s, "
        f"{res.steps} steps, {res.reason}"
    )
    print(
        f"scipy lm      compile       {cold_scipy:7.2f} s, solve {warm_scipy:7.3f} s, "
        f"{sol.nfev} residuals + {sol.njev} Jacobians, status {sol.status}"
    )
    print(f"ratio scipy / rj.fit (warm solve): {warm_scipy / warm_fit:.2f}")
    print(f"largest relative difference of the estimates: {diff:.2e}")
    print("estimates:", {k: round(v, 3) for k, v in res.estimates.items()})


if __name__ == "__main__":
    main()
