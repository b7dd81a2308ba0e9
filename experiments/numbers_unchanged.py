"""Record the command line's numbers, or compare two records to a relative tolerance.

The architecture issue (#38) moves every module; its numbers must not move. Before the move:

    python experiments/numbers_unchanged.py record before/
    # ... the change ...
    python experiments/numbers_unchanged.py record after/
    python experiments/numbers_unchanged.py compare before/ after/   # default rtol 1e-10

``record`` runs ``reproduce --json``, ``comfort --json`` (identical and isotropic tracks,
frequency and time methods), a 64-design ``sweep`` table, ``optimise --json`` and a nonlinear
``simulate`` CSV, each in a fresh process, and writes their outputs to the folder. ``compare``
walks every number of every output (JSON leaves, CSV cells) and prints the worst relative
difference per file; it exits 1 if any exceeds the tolerance or a key or column is missing. A
number that is itself a difference of nearly equal ones (reproduce's ``rel_diff_*`` against the
paper, an active constraint's ``value - limit`` at the optimum, ~1e-7) moves by far more than
1e-10 of itself when its terms move by round-off: ``--atol`` (default 1e-14: the terms are
O(1)) passes an absolute change that small, and such numbers are listed under their file.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

RIDE_JAX = [sys.executable, "-m", "ride_jax"]

NONLINEAR = """\
bump_stop_gap = 0.02
bump_stop_k = 2e5
rebound_stop_gap = 0.04
rebound_stop_k = 2e5
"""

# name -> (arguments, the file it writes or None for stdout JSON)
RUNS = {
    "reproduce.json": (["reproduce", "--json", "--out", "{tmp}/reproduce"], None),
    "comfort_identical_freq.json": (["comfort", "--tracks", "identical", "--json"], None),
    "comfort_isotropic_freq.json": (["comfort", "--tracks", "isotropic", "--json"], None),
    "comfort_identical_time.json": (
        ["comfort", "--tracks", "identical", "--method", "time", "--duration", "20", "--json"],
        None,
    ),
    "comfort_isotropic_time.json": (
        ["comfort", "--tracks", "isotropic", "--method", "time", "--duration", "20", "--json"],
        None,
    ),
    "sweep.csv": (
        [
            "sweep",
            "--n",
            "64",
            "--vary",
            "k_susp=8000:60000:log",
            "--vary",
            "c_seat=100:3000:log",
            "--out",
            "{tmp}/sweep.csv",
            "--quiet",
        ],
        "{tmp}/sweep.csv",
    ),
    "optimise.json": (["optimise", "--json", "--quiet", "--out", "{tmp}/optimise"], None),
    "simulate_nonlinear.csv": (
        [
            "simulate",
            "--vehicle",
            "{tmp}/nonlinear.toml",
            "--road",
            "bump:0.08:0.5",
            "--speed-kmh",
            "40",
            "--duration",
            "3",
            "--out",
            "{tmp}/nonlinear.csv",
        ],
        "{tmp}/nonlinear.csv",
    ),
}


def record(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "nonlinear.toml").write_text(NONLINEAR)
        for name, (args, written) in RUNS.items():
            args = [a.format(tmp=tmp) for a in args]
            print("ride-jax", " ".join(args), flush=True)
            out = subprocess.run(RIDE_JAX + args, capture_output=True, text=True)
            if out.returncode != 0:
                sys.exit(f"{name}: exit {out.returncode}\n{out.stderr}")
            text = out.stdout if written is None else Path(written.format(tmp=tmp)).read_text()
            (folder / name).write_text(text)


def _leaves(value, path=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, value


def _read(path: Path) -> dict:
    if path.suffix == ".json":
        return dict(_leaves(json.loads(path.read_text())))
    rows = list(csv.reader(line for line in path.read_text().splitlines() if line[:1] != "#"))
    header, body = rows[0], rows[1:]
    return {f"[{i}].{h}": row[j] for i, row in enumerate(body) for j, h in enumerate(header)}


def _number(value):
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


# Keys that are not results: wall times, paths, versions.
IGNORED = ("seconds", "time_s", "elapsed", "path", "version", "out", "cache", "files", "written")


def compare(a: Path, b: Path, rtol: float, atol: float) -> int:
    failed = 0
    for name in RUNS:
        left, right = _read(a / name), _read(b / name)
        missing = sorted(set(left) ^ set(right))
        worst, where, absolute = 0.0, "", []
        for key in sorted(set(left) & set(right)):
            if any(word in key.lower() for word in IGNORED):
                continue
            x, y = _number(left[key]), _number(right[key])
            if x is None or y is None:
                if left[key] != right[key]:
                    worst, where = math.inf, f"{key}: {left[key]!r} != {right[key]!r}"
                continue
            if math.isnan(x) and math.isnan(y):
                continue
            rel = abs(x - y) / max(abs(x), abs(y), 1e-300)
            if rel > rtol and abs(x - y) <= atol:
                absolute.append(f"{key}: {x!r} -> {y!r} (relative {rel:.1e})")
                continue
            if rel > worst:
                worst, where = rel, key
        ok = worst <= rtol and not missing
        failed += not ok
        print(f"{'ok  ' if ok else 'FAIL'} {name:32s} worst {worst:.2e} at {where}")
        for key in missing[:5]:
            print(f"     missing on one side: {key}")
        for line in absolute:
            print(f"     within atol, not rtol: {line}")
    return 1 if failed else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("record").add_argument("folder", type=Path)
    cmp = sub.add_parser("compare")
    cmp.add_argument("before", type=Path)
    cmp.add_argument("after", type=Path)
    cmp.add_argument("--rtol", type=float, default=1e-10)
    cmp.add_argument("--atol", type=float, default=1e-14)
    args = parser.parse_args()
    if args.command == "record":
        record(args.folder)
        return 0
    return compare(args.before, args.after, args.rtol, args.atol)


if __name__ == "__main__":
    raise SystemExit(main())
