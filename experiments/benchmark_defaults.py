"""The ratios of issue 41: what the defaults a user runs cost against the headline figures.

Runs the command line in this process (``ride_jax._app.cli.main``, as ``ride-jax`` runs it), so
every case after its first call is warm (compiled programs kept), and prints each case's median
wall time over ``--repeats`` with its spread (min-max), and the ratios:

- ``sweep --metrics seat_aw,head_aw`` (isotropic tracks, the default) against the same sweep with
  ``--tracks identical`` (the headline figures' case): aim <= 1.5x;
- the default table (``sweep`` without ``--metrics``, 33 columns) against the isotropic a_w
  sweep: aim <= 1.3x;
- ``optimise --starts 256`` against ``--starts 64`` (with ``--optimise``; minutes): aim <= 4.5x,
  with the same optimum (objective and design printed for each).

The sweep cases run in turn within each repeat (identical, isotropic, table; then again), so a
machine shared with other work slows them alike; the ratio of medians is printed with the median
and the range of the per-repeat ratios (the same repeat's cases, seconds apart). Every sweep is
``--vary k_susp=8000:60000:log --vary c_seat=50:2000:log`` on the default road and speed::

    python experiments/benchmark_defaults.py [--designs 100000] [--repeats 5] [--optimise]

Only ratios measured in one run compare; seconds depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import statistics
import tempfile
import time
from pathlib import Path

from ride_jax._app.cli import main

VARY = ["--vary", "k_susp=8000:60000:log", "--vary", "c_seat=50:2000:log"]
SWEEPS = {
    "identical a_w": ["--metrics", "seat_aw,head_aw", "--tracks", "identical"],
    "isotropic a_w": ["--metrics", "seat_aw,head_aw"],
    "default table": [],
}


def run_cli(argv: list[str]) -> tuple[float, dict]:
    """Wall time (s) of one in-process ``ride-jax`` call and its ``--json`` summary."""
    out = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(out):
        status = main([*argv, "--json"])
    wall = time.perf_counter() - start
    if status not in (0, 3):  # 3: optimise found no feasible design (still a result)
        raise SystemExit(f"ride-jax {' '.join(argv)} exited {status}")
    return wall, json.loads(out.getvalue())


def bench_sweeps(designs: int, repeats: int, folder: Path) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {name: [] for name in SWEEPS}
    for repeat in range(repeats + 1):  # the first round compiles: not counted
        for i, (name, extra) in enumerate(SWEEPS.items()):
            out = folder / f"sweep{i}.csv"
            argv = ["sweep", "--n", str(designs), *VARY, *extra, "--out", str(out), "--quiet"]
            wall, _ = run_cli(argv)
            if repeat:
                times[name].append(wall)
    return times


def report(times: dict[str, list[float]], designs: int) -> None:
    for name, t in times.items():
        med = statistics.median(t)
        print(
            f"{name:14s} {med:7.2f} s median ({min(t):.2f}-{max(t):.2f}), "
            f"{designs / med:8.0f} designs/s"
        )
    for num, den, aim in (
        ("isotropic a_w", "identical a_w", 1.5),
        ("default table", "isotropic a_w", 1.3),
    ):
        ratio = statistics.median(times[num]) / statistics.median(times[den])
        each = [a / b for a, b in zip(times[num], times[den], strict=True)]
        print(
            f"{num} / {den}: {ratio:.2f}x (per repeat median {statistics.median(each):.2f}, "
            f"{min(each):.2f}-{max(each):.2f}; aim <= {aim}x)"
        )


def bench_optimise(starts: list[int], repeats: int, folder: Path) -> None:
    results = {}
    for n in starts:
        walls = []
        for _ in range(repeats):
            argv = ["optimise", "--starts", str(n), "--out", str(folder / f"o{n}")]
            wall, summary = run_cli(argv)
            walls.append(wall)
        results[n] = statistics.median(walls), summary
        print(
            f"optimise --starts {n}: {results[n][0]:.1f} s median of {repeats} "
            f"({min(walls):.1f}-{max(walls):.1f}); objective {summary.get('objective')!r}, "
            f"design {summary.get('design')!r}"
        )
    lo, hi = min(starts), max(starts)
    print(
        f"optimise --starts {hi} / --starts {lo}: {results[hi][0] / results[lo][0]:.2f}x "
        "(aim <= 4.5x)"
    )


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--designs", type=int, default=100_000, help="designs per sweep (0: no sweeps)"
    )
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats of each case")
    parser.add_argument(
        "--optimise", action="store_true", help="also time optimise --starts (minutes)"
    )
    parser.add_argument(
        "--starts", default="64,256", help="the optimise start counts, comma-separated"
    )
    parser.add_argument(
        "--optimise-repeats", type=int, default=1, help="timed runs of each optimise case"
    )
    return parser.parse_args()


def main_benchmark() -> None:
    args = parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.designs > 0:  # --designs 0: the optimiser's cases alone
            times = bench_sweeps(args.designs, args.repeats, folder)
            print(f"{args.designs} designs, warm, median of {args.repeats} alternated repeats:")
            report(times, args.designs)
        if args.optimise:
            starts = [int(s) for s in args.starts.split(",")]
            bench_optimise(starts, args.optimise_repeats, folder)


if __name__ == "__main__":
    main_benchmark()
