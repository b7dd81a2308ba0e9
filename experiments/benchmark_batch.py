"""Benchmark of batch evaluation: N designs (default 1 000 000) of the stationary seat and head a_w.

Runs every configuration in its own subprocess, so that its peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``) is its own and the forced CPU device count
(``XLA_FLAGS=--xla_force_host_platform_device_count=D``, read only when jax starts) takes effect:

- ``cpu x1``: one CPU device (XLA's own threads over every core);
- ``cpu x D`` for each ``--devices D``: the batch sharded over D forced CPU devices;
- ``gpu``: the default backend, when jax finds a GPU.

Each worker samples N designs (Latin hypercube over the standard problem's k_susp, c_susp, k_seat,
c_seat), compiles once on one chunk (timed apart), then evaluates all N with
:func:`ride_jax.evaluate` (float64). Printed: designs/s (compile excluded), the compile time, the
peak RSS, and the ratio of each configuration's rate to the single-device rate of the same run.
Run:

    python experiments/benchmark_batch.py                 # 1 000 000 designs, cpu x1, x2, x4
    python experiments/benchmark_batch.py --n 100000 --devices 2 --json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

RANGES = (
    "k_susp=10000:60000:log",
    "c_susp=200:6000:log",
    "k_seat=10000:100000:log",
    "c_seat=50:2000:log",
)
METRICS = ("seat_aw", "head_aw")


def worker(n: int, chunk: int, platform_name: str) -> dict:
    """One configuration, in this process: returns its measurements."""
    import resource

    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    import ride_jax as rj

    devices = jax.devices(platform_name) if platform_name else jax.devices()
    t0 = time.perf_counter()
    designs = rj.sample(RANGES, n, method="lhs", seed=0)
    t_sample = time.perf_counter() - t0
    size = min(chunk, n)
    warm = jax.tree.map(lambda x: x[:size], designs)
    t0 = time.perf_counter()
    rj.evaluate(warm, metrics=METRICS, chunk=chunk, devices=devices, progress=False)
    t_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    table = rj.evaluate(designs, metrics=METRICS, chunk=chunk, devices=devices, progress=False)
    t_eval = time.perf_counter() - t0
    assert np.all(np.isfinite(table["seat_aw"])) and np.all(np.isfinite(table["head_aw"]))
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return {
        "designs": n,
        "chunk": chunk,
        "devices": len(devices),
        "platform": devices[0].platform,
        "device_kind": devices[0].device_kind,
        "sample_s": t_sample,
        "first_chunk_s": t_compile,
        "evaluate_s": t_eval,
        "designs_per_s": n / t_eval,
        "peak_rss_mb": peak_kib / 1024,
        "seat_aw_median": float(np.median(table["seat_aw"])),
    }


def run_worker(n: int, chunk: int, *, forced: int | None, platform_name: str) -> dict:
    env = dict(os.environ)
    if forced is not None:
        env["XLA_FLAGS"] = (
            env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={forced}"
        ).strip()
    if platform_name == "cpu":
        env["JAX_PLATFORMS"] = "cpu"
    cmd = [sys.executable, __file__, "--worker", "--n", str(n), "--chunk", str(chunk)]
    cmd += ["--platform", platform_name]
    run = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"worker {cmd} failed:\n{run.stderr[-3000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def has_gpu() -> bool:
    probe = "import jax; print(any(d.platform == 'gpu' for d in jax.devices()))"
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    return run.returncode == 0 and run.stdout.strip().endswith("True")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000, help="designs (default 1 000 000)")
    parser.add_argument(
        "--chunk", type=int, default=None, help="designs per chunk (default: ride_jax.evaluate's)"
    )
    parser.add_argument(
        "--devices",
        type=int,
        action="append",
        default=None,
        help="forced CPU device counts to shard over (repeatable; default 2 and 4)",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--platform", default="", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.chunk is None:
        from ride_jax._design.batch import DEFAULT_CHUNK

        args.chunk = DEFAULT_CHUNK
    if args.n <= 0 or args.chunk <= 0:
        parser.error("--n and --chunk must be >= 1")
    if args.worker:
        print(json.dumps(worker(args.n, args.chunk, args.platform)))
        return 0

    import jax

    runs = {"cpu x1": run_worker(args.n, args.chunk, forced=None, platform_name="cpu")}
    for d in args.devices or [2, 4]:
        runs[f"cpu x{d}"] = run_worker(args.n, args.chunk, forced=d, platform_name="cpu")
    if has_gpu():
        runs["gpu"] = run_worker(args.n, args.chunk, forced=None, platform_name="")
    base = runs["cpu x1"]["designs_per_s"]
    for r in runs.values():
        r["rate_vs_cpu_x1"] = r["designs_per_s"] / base
    info = {
        "machine": platform.processor() or platform.machine(),
        "nproc": os.cpu_count(),
        "jax": jax.__version__,
        "metrics": list(METRICS),
        "ranges": list(RANGES),
        "runs": runs,
    }
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(
        f"{args.n} designs, {', '.join(METRICS)}, float64; "
        f"{info['nproc']} CPUs, jax {jax.__version__}"
    )
    print(
        f"{'configuration':<14}{'designs/s':>11}{'vs x1':>7}{'first chunk':>13}"
        f"{'evaluate':>10}{'peak RSS':>11}"
    )
    for name, r in runs.items():
        print(
            f"{name:<14}{r['designs_per_s']:>11.0f}{r['rate_vs_cpu_x1']:>7.2f}"
            f"{r['first_chunk_s']:>12.1f}s{r['evaluate_s']:>9.1f}s{r['peak_rss_mb']:>8.0f} MB"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
