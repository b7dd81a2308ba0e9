"""A/B latency: one ``ride-jax`` command from two or more checkouts, alternated in one run.

On a shared or throttled machine a command's wall time moves by seconds between runs minutes
apart, so comparing two versions needs their runs interleaved: round 1 of every checkout, then
round 2, and so on. Each run is a fresh interpreter (as a user runs the command), with the
checkout on ``PYTHONPATH``; its wall time and its user + system CPU time are recorded. With a
warm cache (the default) every checkout gets a cache folder of its own, filled by one run first;
``--empty`` gives every run a new empty folder. A checkout may carry ``XLA_FLAGS`` after an
``@``. Prints best and median per checkout. ride_jax's bytecode is not compiled first (as
``benchmark_latency.py`` does): with ``PYTHONDONTWRITEBYTECODE`` set every checkout pays the same
0.2-0.4 s a run for it, so differences hold and absolute times are that much above an
installed package's.

    python experiments/ab_latency.py --rounds 5 old=/path/to/old new=. -- optimise --quiet
    python experiments/ab_latency.py --empty --rounds 4 old=../old new=. -- comfort
    python experiments/ab_latency.py default=. l0=.@--xla_backend_optimization_level=0 -- comfort
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(checkout: str, cache: str, argv: list[str], cwd: str) -> tuple[float, float]:
    path, _, flags = checkout.partition("@")
    env = dict(os.environ, PYTHONPATH=str(Path(path).resolve()), RIDE_JAX_CACHE_DIR=cache)
    env.setdefault("MPLBACKEND", "Agg")
    env["XLA_FLAGS"] = flags
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    run = subprocess.run(
        [sys.executable, "-m", "ride_jax", *argv], env=env, cwd=cwd, capture_output=True, text=True
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if run.returncode not in (0, 3):  # 3: optimise found no feasible design (still a result)
        raise RuntimeError(f"{checkout}: ride-jax {' '.join(argv)} failed: {run.stderr[-2000:]}")
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return wall, cpu


def main() -> None:
    if "--" not in sys.argv:
        sys.exit("usage: ab_latency.py [--rounds N] [--empty] LABEL=CHECKOUT ... -- COMMAND ...")
    split = sys.argv.index("--")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="runs per checkout")
    parser.add_argument("--empty", action="store_true", help="an empty cache for every run")
    parser.add_argument("checkouts", nargs="+", metavar="LABEL=CHECKOUT[@XLA_FLAGS]")
    args = parser.parse_args(sys.argv[1:split])
    argv = sys.argv[split + 1 :]
    bad = [item for item in args.checkouts if "=" not in item]
    if bad:
        sys.exit(f"each checkout is LABEL=PATH[@XLA_FLAGS], got {bad[0]!r}")
    checkouts = dict(item.split("=", 1) for item in args.checkouts)
    with tempfile.TemporaryDirectory() as tmp:
        caches = {label: os.path.join(tmp, f"cache-{label}") for label in checkouts}
        if not args.empty:
            for label, checkout in checkouts.items():
                _run(checkout, caches[label], argv, tmp)  # fills the cache
        times: dict[str, list[tuple[float, float]]] = {label: [] for label in checkouts}
        for r in range(args.rounds):
            for label, checkout in checkouts.items():
                cache = tempfile.mkdtemp(dir=tmp) if args.empty else caches[label]
                times[label].append(_run(checkout, cache, argv, tmp))
            print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    state = "empty" if args.empty else "warm"
    print(f"ride-jax {' '.join(argv)}, {state} cache, {os.cpu_count()} CPUs")
    for label, runs in times.items():
        wall, cpu = [w for w, _ in runs], [c for _, c in runs]
        walls = " ".join(f"{w:.2f}" for w in wall)
        print(
            f"{label:>12}: wall best {min(wall):.2f} median {statistics.median(wall):.2f} s, "
            f"CPU median {statistics.median(cpu):.2f} s  (walls {walls})"
        )


if __name__ == "__main__":
    main()
