"""The ``ride-jax`` command line.

Every subcommand validates its input at the boundary: a user error prints one line on stderr,
naming the parameter, its value and what is allowed, and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["main"]


def _add_vehicle_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vehicle",
        metavar="FILE",
        help="vehicle file (.toml or .json); default: the paper's vehicle",
    )
    p.add_argument(
        "--set",
        metavar="NAME=VALUE",
        action="append",
        default=[],
        help="change one vehicle field (repeatable); VALUE is a number, or four "
        "comma-separated numbers for a per-corner field",
    )


def _vehicle_from_args(args: argparse.Namespace):
    from ._vehicle import load_vehicle, paper_vehicle, parse_assignment

    vehicle = load_vehicle(args.vehicle) if args.vehicle else paper_vehicle()
    changes = dict(parse_assignment(text) for text in args.set)
    return vehicle.replace(**changes) if changes else vehicle


def _print_json(data: Any) -> None:
    print(json.dumps(data, indent=2))


def _cmd_modes(args: argparse.Namespace) -> int:
    import numpy as np

    from ._modes import modes

    vehicle = _vehicle_from_args(args)
    m = modes(vehicle)
    rows = [
        {
            "label": lab,
            "frequency_hz": float(f),
            "damped_frequency_hz": float(fd),
            "damping_ratio": float(z),
        }
        for lab, f, fd, z in zip(
            m.labels,
            np.asarray(m.frequency_hz),
            np.asarray(m.damped_frequency_hz),
            np.asarray(m.damping_ratio),
            strict=True,
        )
    ]
    rows.sort(key=lambda r: r["frequency_hz"])
    if args.json:
        _print_json({"modes": rows})
        return 0
    print(f"{'mode':<9}{'f (Hz)':>10}{'f_d (Hz)':>10}{'zeta':>8}")
    for r in rows:
        print(
            f"{r['label']:<9}{r['frequency_hz']:>10.4f}{r['damped_frequency_hz']:>10.4f}"
            f"{r['damping_ratio']:>8.4f}"
        )
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ._reproduce import reproduce

    progress = None if args.json else (lambda msg: print(f"[reproduce] {msg}", file=sys.stderr))
    results, report = reproduce(args.out, vehicle=_vehicle_from_args(args), progress=progress)
    if args.json:
        _print_json(results)
    else:
        print(report)
        print(f"\nResults written to {args.out}/")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ride-jax",
        description="Vehicle ride comfort with a 10-DOF full-car model and a seated driver.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("modes", help="natural frequencies, damping ratios and mode labels")
    _add_vehicle_options(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("reproduce", help="the paper's tables and figures beside ride_jax's")
    _add_vehicle_options(p)
    p.add_argument(
        "--out",
        metavar="DIR",
        default="ride_jax_results",
        help="output folder (default: ride_jax_results)",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ride-jax`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)  # the command line works in float64
    try:
        return args.func(args)
    except (ValueError, OSError) as err:
        print(f"ride-jax {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
