"""Tune suspension and seat on the standard problem; ride_jax beside a dense sweep and SLSQP.

The standard problem (``ride_jax.standard_problem()``): ISO 8608 class C geometric mean, 80 km/h,
identical tracks, the paper's vehicle; vary k_susp in [10 000, 60 000] N/m, c_susp in [200, 6000]
N s/m (all corners), k_seat in [10 000, 100 000] N/m, c_seat in [50, 2000] N s/m; minimise
J = sqrt((a_w,seat^2 + a_w,head^2) / 2) subject to r.m.s. suspension deflection <= 20 mm and
r.m.s. dynamic tyre force <= static load / 3 at every corner.

Printed side by side:

1. ``ride_jax.optimise`` (augmented Lagrangian over optax L-BFGS, 8 vmapped starts, the first the
   paper's design), wall time including compilation;
2. the best feasible design of a dense batch sweep: a scrambled Sobol sample of 2^15 = 32 768
   designs, uniform in log space over the same bounds, ``jax.vmap`` of the problem's objective and
   constraints in chunks;
3. ``scipy.optimize.minimize(method="SLSQP")`` from several starts, on the same ride_jax
   objective and constraints with ride_jax (forward-mode) gradients, in log coordinates.

Figures (``--out``, default ``tune_suspension_results/``): optimiser history, seat acceleration
PSD before and after with the Wk weighting, Pareto fronts of comfort against road holding and
against suspension travel with the comfort bands shaded (``--no-pareto`` skips them).

``--json`` prints one JSON object instead of the table (which then goes to stderr): ``J``,
``design``, ``feasible``, ``wall_time_s`` (ride_jax's optimise, compilation included), ``sweep``
and ``slsqp`` (each ``design``, ``J``, ``feasible``, ``wall_time_s``; the sweep's ``n`` and
``n_feasible``, SLSQP's per-start ``runs``), ``pareto_tyre_load`` / ``pareto_susp_travel`` unless
``--no-pareto``, and ``ride_jax`` (the full ``OptimiseResult.to_dict()``).

Run: ``python experiments/tune_suspension.py [--out DIR] [--sweep-log2 15] [--no-pareto] [--json]``
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402
from scipy.stats import qmc  # noqa: E402

import ride_jax as rj  # noqa: E402
from ride_jax._design.optimise import (  # noqa: E402
    evaluate_batch,
    problem_evaluator,
    start_designs,
)


def dense_sweep(problem: rj.DesignProblem, log2_n: int, chunk: int = 4096):
    """Best feasible design of a Sobol sample (uniform in log space) of 2**log2_n designs."""
    lo, hi = np.log(problem.lower), np.log(problem.upper)
    u = qmc.Sobol(d=len(lo), scramble=True, seed=0).random_base2(log2_n)
    xs = np.exp(lo + (hi - lo) * u)

    @jax.jit
    def batch(x):
        return jax.vmap(lambda xi: problem.evaluate(problem.vehicle_from_design(xi)))(x)

    t0 = time.perf_counter()
    f, g = [], []
    for i in range(0, len(xs), chunk):
        fi, gi = batch(jnp.asarray(xs[i : i + chunk]))
        f.append(np.asarray(fi))
        g.append(np.asarray(gi))
    f, g = np.concatenate(f), np.concatenate(g)
    ok = np.all(g <= 0, axis=1) & np.isfinite(f)
    best = int(np.flatnonzero(ok)[np.argmin(f[ok])])
    return xs[best], float(f[best]), int(ok.sum()), len(xs), time.perf_counter() - t0


def slsqp(problem: rj.DesignProblem, starts: np.ndarray, batch: int):
    """SLSQP from each start on ride_jax's objective, constraints and gradients (log coords)."""
    evaluator = problem_evaluator(problem)
    lo, hi = np.log(problem.lower), np.log(problem.upper)
    last: dict = {}

    def at(u):
        if last.get("u") is None or not np.array_equal(last["u"], u):
            # Pad to the optimiser's batch size: the same compiled model serves both.
            x = np.repeat(np.exp(u)[None], batch, axis=0)
            last["u"] = np.array(u)
            last["v"] = [v[0] for v in evaluate_batch(evaluator, x)[:4]]
        return last["v"]

    t0 = time.perf_counter()
    results = []
    for x0 in starts:
        res = scipy.optimize.minimize(
            lambda u: (float(at(u)[0]), at(u)[2] * np.exp(u)),
            np.log(x0),
            jac=True,
            method="SLSQP",
            bounds=list(zip(lo, hi, strict=True)),
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda u: -at(u)[1],
                    "jac": lambda u: -at(u)[3] * np.exp(u)[None, :],
                }
            ],
            options={"maxiter": 200, "ftol": 1e-12},
        )
        # SLSQP stops on the constraint from outside: count g <= 1e-6 (20 nm of deflection).
        feasible = bool(np.all(at(res.x)[1] <= 1e-6))
        results.append((np.exp(res.x), float(res.fun), feasible, int(res.nit)))
    ok = [r for r in results if r[2]]
    best = min(ok, key=lambda r: r[1]) if ok else min(results, key=lambda r: np.max(r[1]))
    return best, results, time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="tune_suspension_results", help="output folder")
    parser.add_argument("--starts", type=int, default=8)
    parser.add_argument("--sweep-log2", type=int, default=15, help="sweep size 2^K (>= 2^15)")
    parser.add_argument("--no-pareto", action="store_true", help="skip the Pareto fronts")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    problem = rj.standard_problem()
    names = problem.variable_names
    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731

    t0 = time.perf_counter()
    result = rj.optimise(problem, starts=args.starts, progress=log)
    t_opt = time.perf_counter() - t0
    x_sweep, j_sweep, n_ok, n_sweep, t_sweep = dense_sweep(problem, args.sweep_log2)
    starts = start_designs(problem, 4, seed=1)
    (x_sl, j_sl, ok_sl, _), runs, t_sl = slsqp(problem, starts, args.starts)

    rows = [
        ("ride_jax optimise (L-BFGS, AL)", result.x, result.objective, result.feasible, t_opt),
        (f"dense sweep ({n_sweep} Sobol, {n_ok} feasible)", x_sweep, j_sweep, True, t_sweep),
        (f"scipy SLSQP ({len(runs)} starts, g <= 1e-6)", x_sl, j_sl, ok_sl, t_sl),
    ]
    header = f"{'method':<40}" + "".join(f"{n:>11}" for n in names)
    header += f"{'J (m/s^2)':>11}{'vs ride_jax':>13}{'feasible':>10}{'time (s)':>10}"
    lines = [header]
    for label, x, j, ok, t in rows:
        lines.append(
            f"{label:<40}"
            + "".join(f"{v:>11.5g}" for v in x)
            + f"{j:>11.5f}{100 * (j / result.objective - 1):>12.3f}%{str(ok):>10}{t:>10.1f}"
        )
    paper = result.initial
    lines.append("")
    lines.append(
        f"paper design: J = {paper['comfort_J']:.4f} m/s^2 ({', '.join(paper['comfort_band'])}), "
        f"max r.m.s. suspension deflection {1e3 * max(paper['susp_defl_rms']):.1f} mm "
        f"(limit 20), max tyre-load ratio {max(paper['tyre_load_ratio']):.3f} (limit 0.333): "
        "violates the constraints"
    )
    fin = result.final
    lines.append(
        f"optimised:    J = {fin['comfort_J']:.4f} m/s^2 ({', '.join(fin['comfort_band'])}), "
        f"seat a_w {fin['seat_aw']:.4f}, head a_w {fin['head_aw']:.4f} m/s^2, max deflection "
        f"{1e3 * max(fin['susp_defl_rms']):.3f} mm, max tyre-load ratio "
        f"{max(fin['tyre_load_ratio']):.3f}; active: {', '.join(result.active) or 'none'}"
    )
    lines.append(
        f"ride_jax: {result.iterations} outer iterations, {result.n_feasible_starts}/"
        f"{result.n_starts} starts feasible, wall time {t_opt:.1f} s including compilation "
        f"({platform.machine()}, jax {jax.__version__}, {jax.device_count()} device)"
    )
    report = "\n".join(lines)
    print(report, file=sys.stderr if args.json else sys.stdout)

    rj.plot_optimisation_history(result, out / "history.png")
    scen = problem.scenarios[0]
    rj.plot_seat_psd(
        {"paper": result.vehicle_initial, "optimised": result.vehicle},
        scen.road,
        speed=scen.speed,
        path=out / "seat_psd.png",
    )
    rj.save_vehicle(result.vehicle, out / "optimised_vehicle.toml")
    summary = {
        "J": result.objective,
        "design": result.design,
        "feasible": result.feasible,
        "wall_time_s": t_opt,
        "sweep": {
            "design": dict(zip(names, x_sweep.tolist(), strict=True)),
            "J": j_sweep,
            "feasible": True,
            "n": n_sweep,
            "n_feasible": n_ok,
            "wall_time_s": t_sweep,
        },
        "slsqp": {
            "design": dict(zip(names, x_sl.tolist(), strict=True)),
            "J": j_sl,
            "feasible": ok_sl,
            "wall_time_s": t_sl,
            "runs": [
                {
                    "design": dict(zip(names, np.asarray(x).tolist(), strict=True)),
                    "J": j,
                    "feasible": ok,
                    "iterations": nit,
                }
                for x, j, ok, nit in runs
            ],
        },
        "ride_jax": result.to_dict(),
    }
    if not args.no_pareto:
        fronts = []
        for against in ("tyre_load", "susp_travel"):
            front = rj.optimise_pareto_front(
                problem, against=against, points=8, starts=2, progress=log
            )
            fronts.append(front)
            summary[f"pareto_{against}"] = front.to_dict()
        marks = {
            name: {
                "tyre_load": max(m["tyre_load_ratio"]),
                "susp_travel": max(m["susp_defl_rms"]),
                "comfort": m["comfort_J"],
            }
            for name, m in (("paper", paper), ("optimised", fin))
        }
        rj.plot_pareto(fronts, out / "pareto.png", marks=marks)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "table.txt").write_text(report + "\n")
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(
        f"\nwrote {out}/table.txt, summary.json, history.png, seat_psd.png"
        + ("" if args.no_pareto else ", pareto.png")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
