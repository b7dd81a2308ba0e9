"""Command-line latency: wall time of ``ride-jax`` commands as multiples of ``import jax``.

Each command runs in a fresh interpreter (as a user runs it), with an empty compilation cache
(a new ``RIDE_JAX_CACHE_DIR`` for every run) and with a warm one (the folder the empty run
filled). The yardstick, ``python -c "import jax"``, is measured in the same run, so the ratios
compare like with like on a loaded machine too. Times are the best of ``--repeat`` runs.

The commands run from this checkout (``PYTHONPATH``), with ride_jax's bytecode compiled first
(``compileall``), as an installed package has it (pip compiles it at install) and as jax's own
modules have it: with ``PYTHONDONTWRITEBYTECODE`` set (as on the development VMs) every run of a
command would otherwise compile ride_jax's source again, 0.2-0.4 s that ``import jax`` does not
pay (``--no-bytecode`` measures that).

``--profile`` adds, per command, where an empty-cache run spends its time: the number of
programs compiled and the seconds in tracing, lowering to MLIR and XLA's backend compile (from
``jax.monitoring``), with the slowest programs by name.

    python experiments/benchmark_latency.py [--repeat 3] [--profile] [--json]
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# The targets, as multiples of `import jax` (None: no target for that case).
TARGETS = {
    "help": {"empty": 0.6, "warm": 0.6},
    "modes": {"empty": None, "warm": 2.0},
    "comfort": {"empty": 5.0, "warm": 2.5},
    "optimise": {"empty": 10.0, "warm": 5.0},
    "simulate": {"empty": None, "warm": None},
    "sweep": {"empty": None, "warm": None},
}

_PROFILE = textwrap.dedent(
    """
    import collections, json, sys
    import jax.monitoring
    totals = collections.Counter()
    by_name = collections.Counter()
    count = collections.Counter()
    def listen(event, duration, **kwargs):
        if not event.startswith("/jax/core/compile/"):
            return
        short = event.rsplit("/", 1)[-1].removesuffix("_duration")
        totals[short] += duration
        if short == "backend_compile":
            count["programs"] += 1
            by_name[kwargs.get("fun_name", "?")] += duration
    jax.monitoring.register_event_duration_secs_listener(listen)
    from ride_jax._app.cli import main
    import contextlib, io
    with contextlib.redirect_stdout(io.StringIO()):
        status = main(sys.argv[1:])
    print(json.dumps(dict(status=status, programs=count["programs"], seconds=dict(totals),
                          slowest=by_name.most_common(6))))
    """
)


def _commands(out: Path) -> dict[str, list[str]]:
    return {
        "help": ["--help"],
        "modes": ["modes"],
        "comfort": ["comfort"],
        "optimise": ["optimise", "--quiet", "--out", str(out / "optimise")],
        "simulate": ["simulate", "--duration", "8", "--out", str(out / "run.csv")],
        "sweep": [
            *("sweep", "--n", "48", "--vary", "k_susp=8000:60000:log"),
            *("--vary", "c_susp=200:6000:log", "--out", str(out / "sweep.csv"), "--quiet"),
        ],
    }


def _env(cache: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["RIDE_JAX_CACHE_DIR"] = cache
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _time(argv: list[str], env: dict[str, str], cwd: Path) -> float:
    start = time.perf_counter()
    run = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=900)
    elapsed = time.perf_counter() - start
    if run.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({run.returncode}): {run.stderr[-2000:]}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case; best is kept")
    parser.add_argument("--profile", action="store_true", help="where compile time goes")
    parser.add_argument("--only", metavar="CMD", action="append", help="only these commands")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument(
        "--no-bytecode", action="store_true", help="do not compile ride_jax's bytecode first"
    )
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat must be >= 1, got {args.repeat}")
    if not args.no_bytecode:
        # Written under ride_jax/__pycache__ (git-ignored) for this interpreter's version.
        compileall.compile_dir(ROOT / "ride_jax", quiet=1)
    import jax

    py = sys.executable
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        commands = _commands(tmp)
        if args.only:
            commands = {k: v for k, v in commands.items() if k in args.only}
        base_env = _env("")
        import_jax = min(_time([py, "-c", "import jax"], base_env, tmp) for _ in range(args.repeat))
        rows = {}
        for name, argv in commands.items():
            empty, warm = [], []
            for i in range(args.repeat):
                cache = tmp / f"cache-{name}-{i}"
                empty.append(_time([py, "-m", "ride_jax", *argv], _env(str(cache)), tmp))
            # The warm runs reuse the folder the first empty run filled.
            warm_env = _env(str(tmp / f"cache-{name}-0"))
            warm = [_time([py, "-m", "ride_jax", *argv], warm_env, tmp) for _ in range(args.repeat)]
            rows[name] = {
                "empty_s": min(empty),
                "warm_s": min(warm),
                "empty_x": min(empty) / import_jax,
                "warm_x": min(warm) / import_jax,
                "target_empty_x": TARGETS[name]["empty"],
                "target_warm_x": TARGETS[name]["warm"],
            }
            if args.profile and name != "help":
                run = subprocess.run(
                    [py, "-c", _PROFILE, *argv],
                    env=_env(str(tmp / f"profile-{name}")),
                    cwd=tmp,
                    capture_output=True,
                    text=True,
                    timeout=900,
                )
                if run.returncode != 0:
                    raise RuntimeError(f"profile of {name} failed: {run.stderr[-2000:]}")
                rows[name]["profile"] = json.loads(run.stdout.strip().splitlines()[-1])
    result = {
        "import_jax_s": import_jax,
        "commands": rows,
        "repeat": args.repeat,
        "ride_jax_bytecode": not args.no_bytecode,
        "jax": jax.__version__,
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"import jax: {import_jax:.2f} s (python {result['python']}, jax {result['jax']}, "
        f"{result['cpus']} CPUs, load {load_before[0]:.1f} -> {result['load_average_after'][0]})"
    )
    print(f"{'command':<10}{'empty s':>9}{'x':>7}{'target':>8}{'warm s':>9}{'x':>7}{'target':>8}")
    for name, r in rows.items():
        te = f"{r['target_empty_x']:.1f}" if r["target_empty_x"] else "-"
        tw = f"{r['target_warm_x']:.1f}" if r["target_warm_x"] else "-"
        print(
            f"{name:<10}{r['empty_s']:>9.2f}{r['empty_x']:>7.1f}{te:>8}"
            f"{r['warm_s']:>9.2f}{r['warm_x']:>7.1f}{tw:>8}"
        )
    for name, r in rows.items():
        if "profile" in r:
            p = r["profile"]
            secs = ", ".join(f"{k} {v:.1f} s" for k, v in sorted(p["seconds"].items()))
            slow = ", ".join(f"{n} {s:.1f} s" for n, s in p["slowest"])
            print(f"{name}: {p['programs']} programs compiled; {secs}; slowest: {slow}")


if __name__ == "__main__":
    main()
