"""Benchmark: time-domain r.m.s. seat and head acceleration of many designs on the paper's road.

The paper's road test (80 km/h, 1 mm, 0.8 Hz sine) for 20 s at dt = 1 ms, float64, for a batch of
random designs: ride_jax.simulate_metrics (modal path: blocks of steps as matrix products) against
scipy.signal.lsim and python-control forced_response called in a Python loop, measured in the
same run. Also: compile time, single-design latency, agreement with lsim, and float32 speed and
accuracy (in a subprocess, since x64 is a process-wide switch).

    python experiments/benchmark_time.py [--designs 1024] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

SPEED = 80 / 3.6
DURATION, DT = 20.0, 1e-3
CHANNELS = ("seat_acc", "head_acc")


def random_designs(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Suspension and seat parameters around the paper's values (uniform, per design)."""
    rng = np.random.default_rng(seed)
    return {
        "k_susp": rng.uniform(10e3, 30e3, (n, 1)),
        "c_susp": rng.uniform(100.0, 3000.0, (n, 1)),
        "k_seat": rng.uniform(5e3, 30e3, n),
        "c_seat": rng.uniform(20.0, 600.0, n),
    }


def time_ride_jax(designs, *, repeats: int = 2):
    import jax

    import ride_jax as rj

    batch = rj.paper_vehicle().replace(**designs)
    road = rj.SineRoad()
    kw = dict(speed=SPEED, duration=DURATION, dt=DT, channels=CHANNELS)
    t0 = time.perf_counter()
    m = rj.simulate_metrics(batch, road, **kw)
    jax.block_until_ready(m.rms)
    first = time.perf_counter() - t0
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        m = rj.simulate_metrics(batch, road, **kw)
        jax.block_until_ready(m.rms)
        best = min(best, time.perf_counter() - t0)
    single = rj.paper_vehicle()
    jax.block_until_ready(rj.simulate_metrics(single, road, **kw).rms)  # compile
    t0 = time.perf_counter()
    jax.block_until_ready(rj.simulate_metrics(single, road, **kw).rms)
    latency = time.perf_counter() - t0
    rms = {c: np.asarray(m.rms[c]) for c in CHANNELS}
    return dict(run_s=best, compile_s=max(first - best, 0.0), latency_s=latency, rms=rms)


def reference_loop(designs, indices, solver: str):
    """R.m.s. by scipy.signal.lsim or control.forced_response, one design at a time."""
    import jax

    import ride_jax as rj

    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    idx = [rj.CHANNELS.index(c) for c in CHANNELS]
    out = np.zeros((len(indices), len(CHANNELS)))
    elapsed = 0.0
    for row, i in enumerate(indices):
        car = rj.paper_vehicle().replace(**{k: v[i] for k, v in designs.items()})
        A, B, C, D = (np.asarray(x) for x in jax.device_get(rj.state_space(car)))
        U = np.asarray(rj.wheel_inputs(rj.SineRoad(), car, speed=SPEED, t=t))
        W = np.hstack([U, np.gradient(U, t, axis=0)])
        t0 = time.perf_counter()  # the solver's own time: model build, simulation, r.m.s.
        if solver == "lsim":
            import scipy.signal

            _, y, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, B, C[idx], D[idx]), W, t)
        else:
            import control

            sys_ = control.ss(A, B, C[idx], D[idx])
            y = control.forced_response(sys_, T=t, U=W.T).outputs.T
        out[row] = np.sqrt(np.mean(np.asarray(y).reshape(len(t), -1) ** 2, axis=0))
        elapsed += time.perf_counter() - t0
    return out, elapsed / len(indices)


def float32_child(n: int) -> None:
    """Run in a fresh process without x64: time and r.m.s. in float32, printed as JSON."""
    designs = random_designs(n)
    res = time_ride_jax({k: v.astype(np.float32) for k, v in designs.items()}, repeats=1)
    print(
        json.dumps(
            {
                "run_s": res["run_s"],
                "compile_s": res["compile_s"],
                "rms": {c: v.tolist() for c, v in res["rms"].items()},
            }
        )
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=1024, help="batch size (default 1024)")
    parser.add_argument("--reference-designs", type=int, default=6, help="lsim/control loop size")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--no-float32", action="store_true", help="skip the float32 run")
    parser.add_argument("--float32-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.float32_child:
        float32_child(args.designs)
        return 0

    import jax

    jax.config.update("jax_enable_x64", True)
    designs = random_designs(args.designs)
    ours = time_ride_jax(designs)
    picks = np.linspace(0, args.designs - 1, args.reference_designs).astype(int)
    lsim_rms, lsim_s = reference_loop(designs, picks, "lsim")
    ctrl_rms, ctrl_s = reference_loop(designs, picks[: max(2, len(picks) // 2)], "control")
    ours_rms = np.stack([ours["rms"][c] for c in CHANNELS], axis=1)
    agree = float(np.max(np.abs(ours_rms[picks] - lsim_rms) / np.abs(lsim_rms)))
    result = {
        "designs": args.designs,
        "duration_s": DURATION,
        "dt_s": DT,
        "ride_jax_designs_per_s": args.designs / ours["run_s"],
        "scipy_lsim_designs_per_s": 1.0 / lsim_s,
        "control_forced_response_designs_per_s": 1.0 / ctrl_s,
        "ratio_vs_scipy": args.designs / ours["run_s"] * lsim_s,
        "ratio_vs_control": args.designs / ours["run_s"] * ctrl_s,
        "ride_jax_batch_s": ours["run_s"],
        "compile_s": ours["compile_s"],
        "single_design_latency_s": ours["latency_s"],
        "max_rel_diff_rms_vs_lsim": agree,
        "machine": {
            "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "jax": jax.__version__,
            "python": platform.python_version(),
        },
    }
    if not args.no_float32:
        cmd = [sys.executable, __file__, "--float32-child", "--designs", str(args.designs)]
        child = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
        rms32 = np.stack([np.asarray(child["rms"][c]) for c in CHANNELS], axis=1)
        result["float32_designs_per_s"] = args.designs / child["run_s"]
        result["float32_ratio_vs_scipy"] = args.designs / child["run_s"] * lsim_s
        result["float32_max_rel_diff_rms_vs_float64"] = float(
            np.max(np.abs(rms32 - ours_rms) / np.abs(ours_rms))
        )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key:>40}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
