"""The ``ride-jax`` command line.

Every subcommand validates its input at the boundary: a user error prints one line on stderr,
naming the parameter, its value and what is allowed, and exits with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
from collections.abc import Sequence
from typing import Any, NamedTuple

# Only light modules at the top: ``ride-jax --help`` must answer without importing jax.
from . import cache
from .cache import compilation_cache_dir, enable_compilation_cache, quiet_cache_load_log
from .xla_cpu import set_xla_cpu_flags

__all__ = ["main"]


def _vehicle_from_args(args: argparse.Namespace):
    from .._vehicle.vehicle import load_vehicle, paper_vehicle

    vehicle = load_vehicle(args.vehicle) if args.vehicle else paper_vehicle()
    changes: dict[str, Any] = {}
    for text in args.set:
        name, value = _corner_assignment(text, vehicle, changes)
        changes[name] = value
    return vehicle.replace(**changes) if changes else vehicle


def _corner_assignment(text: str, vehicle, changes: dict) -> tuple[str, Any]:
    """``--set NAME=VALUE``, where NAME may also be a per-corner field with ``_front``,
    ``_rear`` or ``_1`` .. ``_4`` (the spellings ``--vary`` takes): those corners of the field
    set to VALUE, the others kept (from an earlier ``--set`` or the vehicle)."""
    import numpy as np

    from .._design.space import CORNERS, PARAMETER_FIELDS
    from .._vehicle.vehicle import NONLINEAR_CORNER_FIELDS, PER_CORNER, parse_assignment

    name, _, raw = text.partition("=")
    field, _, part = name.strip().rpartition("_")
    if "=" not in text or name.strip() in PARAMETER_FIELDS or part not in CORNERS or not field:
        return parse_assignment(text)
    if field not in PER_CORNER | NONLINEAR_CORNER_FIELDS or part == "all":
        return parse_assignment(text)  # its own message (an unknown field)
    if "," in raw:
        raise ValueError(f"--set {name.strip()} takes one number, got {raw!r}")
    _, value = parse_assignment(f"{field}={raw}")
    current = changes.get(field, getattr(vehicle, field))
    if current is None:  # a nonlinear field the vehicle does not have: no other corners to keep
        raise ValueError(
            f"--set {name.strip()}: this vehicle has no {field}; set all four corners first "
            f"(--set {field}=VALUE)"
        )
    corners = np.broadcast_to(np.asarray(current, dtype=float), (4,)).copy()
    corners[list(CORNERS[part])] = value
    return field, corners.tolist()


MAX_SEED = 2**63 - 1  # jax.random.key and numpy's generators take any seed in [0, 2^63)
BYTES_PER_DESIGN = 1024  # a sweep row: ~40 vehicle fields, metrics, CSV text (generous)


def _warn_coarse_dt(vehicle, dt: float) -> None:
    """One warning line naming --dt where it gives the model's fastest mode fewer than 10
    samples a period (the library's CoarseStepWarning says dt; see _quiet_coarse)."""
    import warnings

    from .._response.nonlinear import coarse_step_message

    message = coarse_step_message(vehicle, dt, "--dt")
    if message is not None:
        warnings.warn(message, stacklevel=2)


def _quiet_coarse(run, *args, **kwargs):
    """``run(*args, **kwargs)`` with the library's coarse-dt warning silenced (the command has
    said it already, naming --dt)."""
    import warnings

    from .._response.nonlinear import CoarseStepWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseStepWarning)
        return run(*args, **kwargs)


def _check_seconds(name: str, value: float, *, zero: bool = False) -> None:
    """A time flag: finite and > 0 s (>= 0 with ``zero``)."""
    import math

    if not (math.isfinite(value) and (value >= 0 if zero else value > 0)):
        raise ValueError(
            f"--{name} must be {'>= 0' if zero else '> 0'} s and finite, got {value!r}"
        )


MAX_SPEED_KMH = 1000.0  # faster than any road vehicle: the model, and the road, are meaningless


def _check_speed_kmh(value: float | None, flag: str = "--speed-kmh") -> None:
    """A speed flag: finite, > 0 and at most :data:`MAX_SPEED_KMH` km/h (None: not given)."""
    import math

    if value is not None and not (math.isfinite(value) and 0 < value <= MAX_SPEED_KMH):
        raise ValueError(f"{flag} must be > 0 and <= {MAX_SPEED_KMH:g} km/h, got {value!r}")


def _check_distinct_outputs(**paths) -> None:
    """Refuse two output flags that name one file (after resolving links and ``..``), before
    any work: the second would overwrite the first. ``paths``: flag -> path (None: not given).
    """
    import os
    from pathlib import Path

    seen: dict[str, str] = {}
    for flag, path in paths.items():
        if path is None:
            continue
        key = os.path.normcase(str(Path(path).resolve()))
        if key in seen:
            raise ValueError(
                f"{seen[key]} and {flag} both write {str(path)!r}; give them different files"
            )
        seen[key] = flag


def _check_seed(value: int, what: str) -> int:
    if not 0 <= value <= MAX_SEED:
        raise ValueError(f"{what} must be an integer in [0, 2^63 - 1], got {value}")
    return value


def _check_history(steps: float, columns: int) -> None:
    """Refuse a time history that would not fit: ``steps`` samples of ``columns`` float64s."""
    from .._checks import MAX_HISTORY_BYTES

    need = steps * (columns + 24) * 8  # the stored history, plus the state and road per step
    if need > MAX_HISTORY_BYTES:
        raise ValueError(
            f"--duration / --dt = {steps:.4g} time steps would store {need / 1e9:.3g} GB, over the "
            f"{MAX_HISTORY_BYTES / 1e9:.3g} GB limit; shorten --duration or raise --dt"
        )


# A time-domain sweep's work: designs x time steps. 1e10 steps are about an hour on a laptop's
# CPU (a few million design-steps per second per core); past that, split the sweep.
MAX_SWEEP_STEPS = 1e10


def _check_sweep_work(n: int, duration: float, dt: float) -> None:
    """Refuse a time-domain sweep whose designs x steps exceed :data:`MAX_SWEEP_STEPS`, or
    one design's history that would not fit (:func:`_check_history`)."""
    _check_seconds("duration", duration)
    _check_seconds("dt", dt)
    steps = duration / dt + 1
    _check_history(steps, 40)
    if n * steps > MAX_SWEEP_STEPS:
        raise ValueError(
            f"--n {n} designs x --duration / --dt = {steps:.4g} time steps is {n * steps:.3g} "
            f"design-steps, over the {MAX_SWEEP_STEPS:.3g} limit (about an hour of CPU); "
            "lower --n or --duration, or raise --dt"
        )


def _road_seed(spec: str) -> int:
    """The seed of an ``iso8608:CLASS:SEED`` road spec (0 for any other), without building it."""
    kind, _, rest = spec.partition(":")
    parts = rest.split(":")
    if kind != "iso8608" or len(parts) != 2:
        return 0
    try:
        return int(parts[1])
    except ValueError:
        return 0  # parse_road_spec's own message


def _memory_bytes() -> float:
    import os

    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 16e9


def _check_designs(n: int) -> None:
    """Refuse a sweep whose table would not fit in a quarter of this machine's memory."""
    if n < 1:
        raise ValueError(f"--n must be >= 1 design, got {n}")
    limit = _memory_bytes() / 4
    if n * BYTES_PER_DESIGN > limit:
        raise ValueError(
            f"--n {n} designs would need about {n * BYTES_PER_DESIGN / 1e9:.3g} GB, over the "
            f"{limit / 1e9:.3g} GB limit (a quarter of this machine's memory, "
            f"{int(limit // BYTES_PER_DESIGN)} designs); split the sweep"
        )


def _check_design(vehicle) -> None:
    """One line when a legal design is physically impossible
    (ride_jax._model.assembly.design_check)."""
    import numpy as np

    from .._model.assembly import MAX_NATURAL_FREQUENCY_HZ, MIN_NATURAL_FREQUENCY_HZ, design_check

    if not hasattr(vehicle, "m_sprung") or np.ndim(vehicle.m_sprung) != 0:
        return
    check = design_check(vehicle)
    load = np.asarray(check.tyre_load, dtype=float)
    if not np.all(np.isfinite(load) & (load > 0)):
        shown = ", ".join(f"{x:.4g}" for x in load)
        raise ValueError(
            f"this design cannot stand at rest: static tyre loads (corners 1-4) {shown} N, "
            "each must be finite and > 0 (check masses, x_seat/y_seat and the geometry)"
        )
    f_min = float(check.min_frequency_hz)
    if not f_min >= MIN_NATURAL_FREQUENCY_HZ:
        raise ValueError(
            f"this design's lowest natural frequency is {f_min:.3g} Hz, must be >= "
            f"{MIN_NATURAL_FREQUENCY_HZ} Hz: a stiffness too small or a mass out of proportion "
            "leaves a mechanism (its damping ratio and damped frequency would be round-off)"
        )
    f_max = float(check.max_frequency_hz)
    if not f_max <= MAX_NATURAL_FREQUENCY_HZ:
        raise ValueError(
            f"this design's highest natural frequency is {f_max:.3g} Hz, must be <= "
            f"{MAX_NATURAL_FREQUENCY_HZ:.0f} Hz: a mass too small or a stiffness out of proportion"
        )


def _check_finite_columns(columns: dict, what: str) -> None:
    """Refuse to write a result with non-finite values (the design or step cannot be simulated)."""
    import numpy as np

    for name, col in columns.items():
        bad = ~np.isfinite(col)
        if np.any(bad):
            first = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{what}: channel {name} is not finite from sample {first} on (t = "
                f"{float(columns['t'][first]):.6g} s); the design is unstable or too stiff to "
                "discretise at this --dt; nothing written"
            )


def _strict_json(data: Any, where: str = "", bad: list[str] | None = None) -> Any:
    """``data`` with every non-finite float replaced by None (JSON null); paths go to ``bad``."""
    import math

    import numpy as np

    if isinstance(data, dict):
        return {
            k: _strict_json(v, f"{where}.{k}" if where else str(k), bad) for k, v in data.items()
        }
    if isinstance(data, list | tuple):
        return [_strict_json(v, f"{where}[{i}]", bad) for i, v in enumerate(data)]
    if isinstance(data, np.ndarray):
        return _strict_json(data.tolist(), where, bad)
    if isinstance(data, np.generic):
        data = data.item()
    if isinstance(data, float) and not math.isfinite(data):
        if bad is not None:
            bad.append(where or "value")
        return None
    return data


def _print_json(data: Any) -> None:
    """Print strict JSON (RFC 8259: no NaN or Infinity); say on stderr which values are null."""
    bad: list[str] = []
    text = json.dumps(_strict_json(data, bad=bad), indent=2, allow_nan=False)
    print(text)
    if bad:
        shown = ", ".join(bad[:6]) + (f" and {len(bad) - 6} more" if len(bad) > 6 else "")
        print(f"ride-jax: warning: non-finite values written as null: {shown}", file=sys.stderr)


def _cmd_modes(args: argparse.Namespace) -> int:
    import numpy as np

    from .._model.modes import modes

    vehicle = _vehicle_from_args(args)
    _check_design(vehicle)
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
    from .reproduce import reproduce

    progress = None if args.json else (lambda msg: print(f"[reproduce] {msg}", file=sys.stderr))
    results, report = reproduce(args.out, vehicle=_vehicle_from_args(args), progress=progress)
    if args.json:
        _print_json(results)
    else:
        print(report)
        print(f"\nResults written to {args.out}/")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    import io

    import numpy as np

    from .._io import check_output_file, write_bytes_atomic, write_text_atomic
    from .._response.simulate import simulate
    from .._road.roads import for_vehicle, parse_road_spec

    out = check_output_file(args.out, what="--out", suffixes=(".csv", ".npz"))
    suffix = out.suffix.lower()
    if args.plot:
        check_output_file(out.with_suffix(".png"), what="--plot figure", suffixes=(".png",))
    if args.damper_plot is not None:
        check_output_file(args.damper_plot, what="--damper-plot", suffixes=(".png",))
    _check_distinct_outputs(
        **{
            "--out": out,
            "--plot (FILE.png beside --out)": out.with_suffix(".png") if args.plot else None,
            "--damper-plot": args.damper_plot,
        }
    )
    _check_speed_kmh(args.speed_kmh)
    _check_seconds("duration", args.duration)
    _check_seconds("dt", args.dt)
    _check_history(args.duration / args.dt + 1, 40)
    vehicle = _vehicle_from_args(args)
    road, seed = parse_road_spec(args.road, tracks=args.tracks)
    _check_seed(seed, f"--road {args.road!r}: the seed")
    road = for_vehicle(road, vehicle)  # isotropic tracks and CRG tyres: this vehicle's track
    _check_design(vehicle)
    _warn_coarse_dt(vehicle, args.dt)
    import jax

    n = int(args.duration / args.dt) + 1
    if n > 200_000:
        print(f"[simulate] {n} time steps ...", file=sys.stderr)
    resp = _quiet_coarse(
        simulate,
        vehicle,
        road,
        speed=args.speed_kmh / 3.6,
        duration=args.duration,
        dt=args.dt,
        key=jax.random.key(seed),
    )
    first = ("head_acc", "body_acc", "seat_acc", "bounce", "pitch", "roll")
    names = first + tuple(c for c in resp.names if c not in first)  # nonlinear: more channels
    columns = {"t": np.asarray(resp.t)}
    columns.update({c: np.asarray(resp[c]) for c in names})
    road_u = np.asarray(resp.road)
    columns.update({f"road_{i + 1}": road_u[:, i] for i in range(4)})
    _check_finite_columns(columns, "simulate")
    if suffix == ".csv":
        table = np.column_stack(list(columns.values()))
        buf = io.StringIO()
        np.savetxt(buf, table, delimiter=",", header=",".join(columns), comments="", fmt="%.10g")
        write_text_atomic(out, buf.getvalue())
    else:
        buf = io.BytesIO()
        np.savez(buf, **columns)
        write_bytes_atomic(out, buf.getvalue())
    written = [str(out)]
    from .._vehicle.vehicle import has_nonlinear

    if args.plot:
        png = out.with_suffix(".png")
        title = f"{args.road} at {args.speed_kmh:g} km/h"
        if has_nonlinear(vehicle):  # stops and lift-off: the events figure
            from .plot_nonlinear import plot_nonlinear_events

            plot_nonlinear_events(resp, png, title=title)
        else:
            from .plot import plot_response

            plot_response(resp, png, title=title)
        written.append(str(png))
    if args.damper_plot:
        from .plot_nonlinear import plot_damper_curve

        written.append(str(plot_damper_curve(vehicle, args.damper_plot)))
    seat = columns["seat_acc"]
    print(
        f"{len(columns['t'])} samples, dt = {args.dt:g} s; seat acc. r.m.s. "
        f"{np.sqrt(np.mean(seat**2)):.4g} m/s^2, peak {np.max(np.abs(seat)):.4g} m/s^2; "
        f"wrote {', '.join(written)}"
    )
    tyres = [f"tyre_force_{i}" for i in range(1, 5)]
    if all(c in columns for c in tyres) and not bool(getattr(vehicle, "tyre_lift_off", False)):
        from .._model.assembly import static_equilibrium
        from .._response.lift_off import lift_off_fraction, lift_off_warning

        static = np.asarray(static_equilibrium(vehicle).tyre_load, dtype=float)
        fraction = lift_off_fraction(np.stack([columns[c] for c in tyres], 1), static)
        warn = lift_off_warning(fraction, what="time", linear=not has_nonlinear(vehicle))
        if warn:
            print(f"ride-jax simulate: {warn}", file=sys.stderr)
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    import jax
    import numpy as np

    from .._design.batch import evaluate
    from .._design.columns import DEFAULT_METRICS
    from .._design.problem import load_problem, standard_problem
    from .._design.sample import sample
    from .._design.space import Condition, parse_parameter
    from .._design.table import check_output_path
    from .._io import check_output_file
    from .._road.roads import for_vehicle, is_stationary

    ranges = [parse_parameter(text) for text in args.vary]
    if not ranges:
        raise ValueError("--vary NAME=LO:HI[:log] is required (repeatable)")
    _check_designs(args.n)
    _check_seed(args.seed, "--seed")
    _check_speed_kmh(args.speed_kmh)
    if args.chunk is not None and args.chunk < 1:
        raise ValueError(f"--chunk must be >= 1 design, got {args.chunk}")
    out = check_output_file(args.out, what="--out", suffixes=(".csv", ".npz"))
    if args.plot:
        check_output_file(out.with_suffix(".png"), what="--plot figure", suffixes=(".png",))
    vehicle = _vehicle_from_args(args)
    _check_seed(_road_seed(args.road), f"--road {args.road!r}: the seed")
    drive = Condition.from_spec(
        args.road,
        args.speed_kmh,
        tracks=args.tracks,
        duration=args.duration,
        dt=args.dt,
        t_start=args.t_start,
    )
    iso = is_stationary(drive.road)
    if not iso:  # the time domain: one line where --dt is coarse for the base vehicle
        _check_sweep_work(args.n, args.duration, args.dt)
        _warn_coarse_dt(vehicle, args.dt)
    if iso:  # isotropic tracks: the base vehicle's (a CRG road's tyres follow each design's)
        drive = dataclasses.replace(drive, road=for_vehicle(drive.road, vehicle))
    from .._vehicle.vehicle import has_nonlinear

    nonlinear = has_nonlinear(vehicle)
    if args.metrics:
        metrics = tuple(m.strip() for m in args.metrics.split(",") if m.strip())
    elif nonlinear:  # the simulated design metrics (stops, lift-off) rather than linearised ones
        metrics = ("time_metrics", "feasible")
    elif iso:
        metrics = (*DEFAULT_METRICS, "feasible")
    else:
        metrics = ("seat_acc_rms", "head_acc_rms", "seat_acc_peak", "head_acc_peak")
    from .._design.columns import _is_time_domain

    if iso and any(_is_time_domain(m) for m in metrics):  # simulated on an ISO road too
        _check_sweep_work(args.n, args.duration, args.dt)
    problem = None
    if "feasible" in metrics:
        if args.problem:
            problem = load_problem(args.problem)
        elif nonlinear:  # the standard limits, simulated on the sweep's own drive
            problem = standard_problem().replace(scenarios=(drive,), vehicle=vehicle, domain="time")
        elif iso:
            # The standard problem's limits on the sweep's own condition.
            scenario = Condition(road=drive.road, speed=drive.speed)
            problem = standard_problem().replace(scenarios=(scenario,), vehicle=vehicle)
        else:
            raise ValueError("metric 'feasible' on a non-ISO road needs --problem FILE")
    out = Path(args.out)
    check_output_path(out)
    plot_path = out.with_suffix(".png") if args.plot else None
    designs = sample(ranges, args.n, method=args.method, seed=args.seed, vehicle=vehicle)
    n_run = len(np.atleast_1d(np.asarray(designs.m_sprung)))
    if n_run != args.n:
        m = round(n_run ** (1 / len(ranges)))
        print(
            f"ride-jax sweep: note: --method grid runs {m}^{len(ranges)} = {n_run} "
            f"design{'s' if n_run != 1 else ''} (the largest full grid within --n {args.n})",
            file=sys.stderr,
        )
    start = time.perf_counter()
    table = evaluate(
        designs,
        drive,
        metrics=metrics,
        problem=problem,
        parameters=[r.name for r in ranges],
        **({} if args.chunk is None else {"chunk": args.chunk}),
        progress=not args.quiet,
        out=out,
    )
    elapsed = time.perf_counter() - start
    if plot_path is not None:
        from .plot import plot_sweep

        plot_sweep(
            table,
            plot_path,
            title=f"{len(designs.m_sprung)} designs, {args.road}, {args.speed_kmh:g} km/h",
        )
    n = len(next(iter(table.values())))
    summary: dict[str, Any] = {
        "designs": n,
        "seconds": elapsed,
        "designs_per_second": n / elapsed if elapsed > 0 else None,
        "devices": len(jax.devices()),
        "out": str(out),
        "plot": None if plot_path is None else str(plot_path),
    }
    if "feasible" in table:
        feasible = table["feasible"].astype(bool)
        summary["feasible"] = int(feasible.sum())
        if feasible.any() and "comfort" in table:
            best = int(np.flatnonzero(feasible)[np.argmin(table["comfort"][feasible])])
            summary["best_feasible"] = {
                **{r.name: float(table[r.name][best]) for r in ranges},
                "comfort": float(table["comfort"][best]),
            }
    if args.json:
        _print_json(summary)
    else:
        rate = summary["designs_per_second"]
        print(
            f"{n} design{'s' if n != 1 else ''} in {elapsed:.3g} s"
            + (f" ({rate:.3g} designs/s" if rate is not None else " (")
            + f" on {summary['devices']} device{'s' if summary['devices'] != 1 else ''})"
        )
        if "feasible" in summary:
            print(f"feasible: {summary['feasible']} of {n}")
        if "best_feasible" in summary:
            best = ", ".join(f"{k}={v:.6g}" for k, v in summary["best_feasible"].items())
            print(f"most comfortable feasible design: {best}")
        print(f"table written to {out}" + (f", figure to {plot_path}" if plot_path else ""))
    return 0


def _cmd_optimise(args: argparse.Namespace) -> int:
    import json as _json
    from pathlib import Path

    from .._design.optimise import MAX_STARTS, OptimisationNaNError, optimise
    from .._design.problem import load_problem, problem_with, standard_problem
    from .._io import check_writable_dir, staged_dir, write_text_atomic
    from .._road.roads import is_stationary
    from .._vehicle.vehicle import save_vehicle
    from .plot import plot_optimisation_history, plot_seat_psd, prepare_figures

    if args.starts < 1:
        raise ValueError(f"--starts must be >= 1, got {args.starts}")
    if args.starts > MAX_STARTS:
        raise ValueError(
            f"--starts must be <= {MAX_STARTS} (each start is a whole optimisation run), "
            f"got {args.starts}"
        )
    _check_speed_kmh(args.speed_kmh)
    problem = load_problem(args.problem) if args.problem else standard_problem()
    if args.vehicle or args.set:
        problem = problem.replace(vehicle=_vehicle_from_args(args))
    if args.domain is not None:
        problem = problem.replace(domain=args.domain)
    if args.road is not None and problem.domain != "time":
        kind, _, rest = args.road.partition(":")
        if kind != "iso8608" or not rest or ":" in rest:
            raise ValueError(
                f"--road {args.road!r}: the frequency domain takes iso8608:CLASS (A-H); other "
                "roads (events, crg:FILE, profile:FILE) need --domain time"
            )
    timed = {k: getattr(args, k) for k in ("duration", "dt", "t_start")}
    if any(v is not None for v in timed.values()):
        if problem.domain != "time":
            raise ValueError("--duration, --dt and --t-start need --domain time")
        first = problem.scenarios[0].replace(**{k: v for k, v in timed.items() if v is not None})
        problem = problem.replace(scenarios=(first, *problem.scenarios[1:]))
    vary = None
    if args.vary:
        # NAME or NAME=LO:HI[:log] (the sweep spelling), comma-separated or repeated.
        vary = [v for text in args.vary for v in text.split(",") if v.strip()]
    if args.road is not None:
        _check_seed(_road_seed(args.road), f"--road {args.road!r}: the seed")
    problem = problem_with(problem, vary=vary, road=args.road, speed_kmh=args.speed_kmh)
    if problem.domain == "time":  # each start simulates every scenario: one history must fit
        for scenario in problem.scenarios:
            _check_history(scenario.duration / scenario.dt + 1, 40)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {args.out!r} exists and is not a folder")
    check_writable_dir(out, what="--out")
    progress = None if args.quiet else (lambda msg: print(f"[optimise] {msg}", file=sys.stderr))
    scen = problem.scenarios[0]
    psd = is_stationary(scen.road)  # a time-domain problem may start on an event
    # The optimiser's program runs for seconds without the GIL: meanwhile import matplotlib and
    # load the seat-PSD figure's program, so that the figures are drawn at once afterwards.
    initial = problem.vehicle_from_design(problem.initial_design()) if psd else None
    try:
        result = optimise(
            problem,
            starts=args.starts,
            method=args.method,
            progress=progress,
            while_running=lambda: prepare_figures(initial, scen.road, speed=scen.speed),
        )
    except OptimisationNaNError as err:
        raise ValueError(str(err)) from None
    data = result.to_dict()
    shown = out
    out = staged_dir(out, what="--out")  # a hidden folder beside it until the command ends
    write_text_atomic(out / "result.json", _json.dumps(data, indent=2) + "\n")
    save_vehicle(result.vehicle, out / "optimised_vehicle.toml")
    plot_optimisation_history(result, out / "history.png")
    if psd:
        plot_seat_psd(
            {"initial": result.vehicle_initial, "optimised": result.vehicle},
            scen.road,
            speed=scen.speed,
            path=out / "seat_psd.png",
        )
    status = EXIT_OK if result.status == "feasible" else EXIT_INFEASIBLE
    if status != EXIT_OK:
        print(
            f"ride-jax optimise: no start met every constraint; the least-violating design is "
            f"written to {shown}/ (exit status {EXIT_INFEASIBLE})",
            file=sys.stderr,
        )
    if args.json:
        summary = {k: v for k, v in data.items() if k not in ("history", "problem")}
        _print_json(summary)
        return status
    print(f"{result.status}: objective {result.objective_initial:.4g} -> {result.objective:.4g}")
    for name, value in result.design.items():
        print(f"  {name:<16}{result.design_initial[name]:>12.6g} -> {value:.6g}")
    print(
        f"comfort: {', '.join(result.initial['comfort_band'])} -> "
        f"{', '.join(result.final['comfort_band'])}"
    )
    print(f"active constraints: {', '.join(result.active) or 'none'}")
    for msg in result.messages:
        print(f"note: {msg}")
    print(
        f"{result.iterations} outer iterations, {result.n_feasible_starts}/{result.n_starts} "
        f"starts feasible, {result.wall_time_s:.1f} s; wrote {shown}/result.json, "
        "optimised_vehicle.toml, history.png" + (", seat_psd.png" if psd else "")
    )
    return status


# --- issue 16: the seat's three axes and daily exposure (kept apart from _cmd_comfort) ----------


def _comfort_seat_axes(
    args, vehicle, road, speed, seat: dict, resp=None, keep=None, stationary=None
) -> dict:
    """Add ``aw_x``, ``aw_y``, ``aw_z`` (= ``aw``) and ``total_value`` to ``seat``; return the
    ``exposure`` entry for the comfort output (EU 2002/44/EC, ISO 2631-1 Annex B and D).

    Frequency method: stationary Wd a_w of ``seat_acc_x``/``seat_acc_y`` and the Wf a_w of
    ``seat_acc`` from ``stationary`` (:func:`ride_jax._response.whole_body.stationary_comfort`'s
    values as
    floats); VDV is then the estimated VDV. Time method: the simulated axes,
    weighted over the whole history and evaluated after ``--t-start``; VDV as measured.
    """
    import numpy as np

    from .._comfort.exposure import exposure_assessment, signal_exposure_assessment
    from .._response.whole_body import SEAT_AXES, SEAT_AXIS_CHANNELS, seat_axes_time_report

    hours = args.exposure_h
    if resp is None:
        # From the one stationary program of _cmd_comfort (ride_jax._response.whole_body's
        # stationary_comfort: Wd for x and y, Wf for motion sickness, as ISO 2631-1).
        aw = {"x": stationary["seat_aw_x"], "y": stationary["seat_aw_y"], "z": float(seat["aw"])}
        aw_wf = stationary["seat_aw_wf"]
        band_hz = [float(road.n_min) * speed, float(road.n_max) * speed]
        assessment = exposure_assessment(aw, hours, aw_wf=aw_wf).to_dict()
        wf_note = (
            f"a_wf integrates the road band {band_hz[0]:.3g}-{band_hz[1]:.4g} Hz (n_min v to "
            "n_max v); Wf's pass band is 0.08-0.63 Hz"
            + (
                f", so its part below {band_hz[0]:.3g} Hz is missing (lower the road's n_min)"
                if band_hz[0] > 0.08
                else ""
            )
        )
        if band_hz[0] >= 0.63:
            # The road band starts above Wf's pass band: the dose would be a tail artefact.
            assessment.update(aw_wf=None, msdv=None, illness_percent=None)
            wf_note = f"road band starts at {band_hz[0]:.3g} Hz, above Wf's 0.63 Hz: no MSDV"
        seat.update(_axis_dict(aw))  # seat.aw stays the Wk value of ride_metrics (= aw_z)
    else:
        signals = {c: np.asarray(resp[c]) for c in SEAT_AXIS_CHANNELS}
        report = seat_axes_time_report(signals, args.dt, keep)
        seat.update(report)
        measured_s = float(np.count_nonzero(keep)) * args.dt
        # Each axis weighted over the whole history, evaluated after --t-start (measured VDV,
        # linear and exponential MTVV, the Wf dose of the vertical axis).
        axes = {a: signals[c] for a, c in zip(SEAT_AXES, SEAT_AXIS_CHANNELS, strict=True)}
        assessment = signal_exposure_assessment(axes, args.dt, hours, keep=keep).to_dict()
        band_hz = None
        wf_note = (
            f"a_wf from {measured_s:.4g} s of simulated seat acceleration; Wf reaches 0.08 Hz "
            "(12 s periods), so a record of several minutes is needed for a stable value"
        )
    assessment["msdv_band_hz"] = band_hz
    assessment["msdv_note"] = wf_note
    return {"exposure": assessment}


def _comfort_plot(args, vehicle, road, speed, out: dict, resp=None, keep=None) -> None:
    """``comfort --seat-card FILE.png``: per-axis weighted seat PSD and the seat-comfort card."""
    import numpy as np

    from .._response.whole_body import (
        SEAT_AXES,
        SEAT_AXIS_CHANNELS,
        SEAT_AXIS_WEIGHTINGS,
        seat_axes_psd,
    )
    from .plot import plot_seat_comfort

    if resp is None:
        lo = max(0.1, float(road.n_min) * speed)
        psd = seat_axes_psd(vehicle, road, np.geomspace(lo, 80.0, 400), speed=speed)
    else:
        from scipy.signal import welch

        from .._comfort.weighting import weight_signal

        curves = {}
        for axis, channel, wname in zip(
            SEAT_AXES, SEAT_AXIS_CHANNELS, SEAT_AXIS_WEIGHTINGS, strict=True
        ):
            a = weight_signal(np.asarray(resp[channel], dtype=float), args.dt, wname)[keep]
            f, p = welch(a, fs=1.0 / args.dt, nperseg=min(a.size, int(round(20.0 / args.dt))))
            curves[axis] = p[1:]
        band = (f[1:] >= 0.1) & (f[1:] <= 80.0)
        psd = (f[1:][band], {k: v[band] for k, v in curves.items()})
    plot_seat_comfort(
        psd,
        out["seat"],
        args.seat_card,
        title=f"{args.road} at {args.speed_kmh:g} km/h ({args.method} method)",
        exposure=out.get("exposure"),
        seat_frequency_hz=out.get("seat_frequency_hz"),
        seat_transmissibility=out["seat"].get("seat_factor"),
        resonance_hz=out["seat"].get("resonance_hz"),
    )


def _check_exposure_h(value: float) -> None:
    import math

    if not (math.isfinite(value) and 0 < value <= 24):
        raise ValueError(f"--exposure-h must be a daily exposure within (0, 24] h, got {value!r}")


def _axis_dict(aw: dict) -> dict:
    """aw_x, aw_y, aw_z, total value and its Annex C band from the three axis values."""
    from .._response.whole_body import axis_keys

    return axis_keys(aw)


# exposure's health_b1 ("below", "caution", "above") as the text report's preposition
_ZONE_WORDS = {"caution": "inside"}


def _print_seat_axes(seat: dict, out: dict) -> None:
    """Text lines for the seat's three axes and the exposure entry."""
    print(
        f"  seat axes a_w (x Wd, y Wd, z Wk) {seat['aw_x']:.4g}, {seat['aw_y']:.4g}, "
        f"{seat['aw_z']:.4g} m/s^2; total value (6.5, k = 1, 1, 1) {seat['total_value']:.4g} "
        f"m/s^2: {seat['total_value_band']}"
    )
    _print_exposure(out)


def _print_exposure(out: dict) -> None:
    """Text lines for the ``exposure`` entry (A(8), VDV, Annex B, motion sickness)."""
    e = out.get("exposure")
    if not e:
        return
    t = e["exposure_h"]
    print(
        f"  exposure {t:g} h/day (EU 2002/44/EC): A(8) {e['a8']:.4g} m/s^2 ({e['a8_axis']} axis), "
        f"{e['a8_verdict']} (0.5 / 1.15); VDV {e['vdv']:.4g} m/s^1.75 ({e['vdv_source']}), "
        f"{e['vdv_verdict']} (9.1 / 21)"
    )
    if e["caution_zone_b1"] is not None:
        lo, hi = e["caution_zone_b1"]
        print(
            f"  ISO 2631-1 Annex B at {t:g} h: highest k a_w {e['health_aw']:.4g} m/s^2 is "
            f"{_ZONE_WORDS.get(e['health_b1'], e['health_b1'])} the B.1 caution zone "
            f"{lo:.3g}-{hi:.3g} m/s^2 (B.2: {e['health_b2']})"
        )
    if e["msdv"] is not None:
        print(
            f"  motion sickness (Wf): a_wf {e['aw_wf']:.4g} m/s^2, MSDV {e['msdv']:.4g} "
            f"m/s^1.5 over {t:g} h, about {e['illness_percent']:.3g} % may vomit ({e['msdv_note']})"
        )
    else:
        print(f"  motion sickness: {e['msdv_note']}")


class _MethodResult(NamedTuple):
    """What one ``comfort`` method measured: the Wk reports of seat, head and floor, the
    per-corner r.m.s. deflection (m), tyre force (N) and static load (N), the time method's
    lift-off keys, and what the seat axes and the seat card need of the method (the simulated
    response and its evaluation mask, or the stationary values)."""

    seat: dict
    head: dict
    floor: dict
    defl: Any
    force: Any
    static: Any
    time_extra: dict
    resp: Any = None
    keep: Any = None
    stationary: dict | None = None


def _check_comfort_args(args: argparse.Namespace) -> None:
    """``comfort``'s flags that need no vehicle: one line each, exit 2."""
    import math

    _check_speed_kmh(args.speed_kmh)
    if args.travel is not None and not (math.isfinite(args.travel) and args.travel > 0):
        raise ValueError(f"--travel must be > 0 m (working space each way), got {args.travel!r}")
    if args.plot is not None:
        from .._io import check_writable_dir

        if not args.plot.lower().endswith(".png"):
            raise ValueError(f"--plot {args.plot!r} must end in .png")
        check_writable_dir(args.plot, what="--plot")
    _check_exposure_h(args.exposure_h)
    if args.seat_card:
        from .._io import check_writable_dir

        if not args.seat_card.lower().endswith(".png"):
            raise ValueError(f"--seat-card {args.seat_card!r} must end in .png")
        check_writable_dir(args.seat_card, what="--seat-card")
    _check_distinct_outputs(**{"--plot": args.plot, "--seat-card": args.seat_card or None})


def _comfort_frequency(args, vehicle, road, speed: float) -> _MethodResult:
    """``--method frequency``: every stationary number from one compiled program
    (:func:`ride_jax._response.whole_body.stationary_comfort`); static loads from numpy."""
    import numpy as np

    from .._model.assembly import static_equilibrium
    from .._response.frequency import REPORT_SOLVER
    from .._response.whole_body import stationary_comfort
    from .._road.roads import is_stationary

    if not is_stationary(road):
        raise ValueError(
            f"--method frequency needs an ISO 8608 road (--road iso8608:CLASS), got "
            f"{args.road!r}; use --method time for this road"
        )
    values = stationary_comfort(vehicle, road, speed=speed, solver=REPORT_SOLVER)
    stationary = {k: float(v) for k, v in values.items()}
    return _MethodResult(
        seat={"aw": stationary["seat_aw"]},
        head={"aw": stationary["head_aw"]},
        floor={"aw": stationary["floor_aw"]},
        defl=np.array([stationary[f"susp_defl_rms_{i}"] for i in range(1, 5)]),
        force=np.array([stationary[f"tyre_force_rms_{i}"] for i in range(1, 5)]),
        static=np.asarray(static_equilibrium(vehicle).tyre_load, dtype=float),
        time_extra={},
        stationary=stationary,
    )


def _check_comfort_time_args(args: argparse.Namespace, vehicle) -> None:
    """``--method time``'s --duration, --dt and --t-start (one line each, exit 2)."""
    from .._comfort.weighting import check_weighting_dt

    for name in ("duration", "dt", "t_start"):
        _check_seconds(name.replace("_", "-"), getattr(args, name), zero=name == "t_start")
    _check_history(args.duration / args.dt + 1, 40)
    check_weighting_dt(args.dt, "--dt")  # Nyquist >= 80 Hz: ISO 2631-1's band
    _warn_coarse_dt(vehicle, args.dt)
    if args.t_start + 1.0 > args.duration:
        raise ValueError(
            f"--duration {args.duration} s must exceed --t-start {args.t_start} s by at least "
            "the 1 s running r.m.s. window"
        )


def _comfort_time(args, vehicle, road, speed: float, seed: int) -> _MethodResult:
    """``--method time``: simulate, weight the whole history (the filter starts from rest) and
    evaluate after ``--t-start``."""
    import jax
    import numpy as np

    from .._comfort.metrics import signal_report
    from .._model.assembly import static_equilibrium
    from .._response.lift_off import lift_off_fraction, min_tyre_load
    from .._response.simulate import simulate

    _check_comfort_time_args(args, vehicle)
    chans = (
        "seat_acc",
        "head_acc",
        "floor_acc",
        *(f"susp_defl_{i}" for i in range(1, 5)),
        *(f"tyre_force_{i}" for i in range(1, 5)),
        "seat_acc_x",  # issue 16: the seat's fore-aft and lateral axes (_comfort_seat_axes)
        "seat_acc_y",
        *(  # issue 16 item 3: every extra occupant's seat axes and head
            f"{c}@{o.name}"
            for o in vehicle.occupants
            for c in ("seat_acc_x", "seat_acc_y", "seat_acc", "head_acc")
        ),
    )
    resp = _quiet_coarse(
        simulate,
        vehicle,
        road,
        speed=speed,
        duration=args.duration,
        dt=args.dt,
        key=jax.random.key(seed),
        channels=chans,
    )
    keep = np.asarray(resp.t) >= args.t_start
    wk = ("seat_acc", "head_acc", "floor_acc")
    seat, head, floor = (signal_report(resp[c], args.dt, "Wk", keep) for c in wk)
    defl = np.array(
        [np.sqrt(np.mean(np.asarray(resp[f"susp_defl_{i}"])[keep] ** 2)) for i in range(1, 5)]
    )
    forces = np.stack([np.asarray(resp[f"tyre_force_{i}"])[keep] for i in range(1, 5)], 1)
    static = np.asarray(static_equilibrium(vehicle).tyre_load, dtype=float)
    time_extra = {
        "lift_off_fraction": lift_off_fraction(forces, static).tolist(),
        "min_tyre_load_n": min_tyre_load(forces, static).tolist(),
    }
    force = np.sqrt(np.mean(forces**2, axis=0))
    return _MethodResult(seat, head, floor, defl, force, static, time_extra, resp, keep)


def _comfort_resonance(vehicle, r: _MethodResult) -> tuple[float, float, float]:
    """The occupied seat's resonance (Hz) and floor-to-seat transmissibility there, and the
    seat pan's own mode (Hz)."""
    import numpy as np

    from .._model.modes import modes
    from .._response.seat import seat_resonance

    m_ = modes(vehicle)
    f_seat = float(np.asarray(m_.frequency_hz)[m_.labels.index("seat")])
    if r.stationary is None:
        f_res, t_peak = (float(x) for x in seat_resonance(vehicle))
    else:
        f_res, t_peak = r.stationary["resonance_hz"], r.stationary["transmissibility_peak"]
    return f_res, t_peak, f_seat


def _comfort_seat_head(args, vehicle, road, speed: float, r: _MethodResult) -> tuple:
    """Complete the seat and head entries of ``r`` (in place, keys in their order): the seat's
    Annex C bands, its three axes, resonance and SEAT factor; the head's null verdict. Returns
    the exposure entry, the occupied seat's resonance (Hz) and the seat pan's mode (Hz)."""
    import math

    from .._comfort.metrics import comfort_band

    seat, head, floor = r.seat, r.head, r.floor
    band = comfort_band(seat["aw"])
    seat["band"] = band.main
    seat["bands"] = list(band.all)
    # ISO 2631-1 evaluates the seat surface, not the head: the head a_w is a body response
    # (kept in the objective), so it gets no Annex C verdict. The keys stay, as null.
    head["band"] = None
    head["bands"] = None
    head["note"] = "body response, not an ISO 2631-1 evaluation position: no Annex C verdict"
    whole_body = _comfort_seat_axes(args, vehicle, road, speed, seat, r.resp, r.keep, r.stationary)
    f_res, t_peak, f_seat = _comfort_resonance(vehicle, r)
    seat.update(
        resonance_hz=f_res,
        transmissibility_peak=t_peak,
        seat_factor=seat["aw"] / floor["aw"] if floor["aw"] > 0 else math.nan,
        seat_pan_mode_hz=f_seat,
    )
    return whole_body, f_res, f_seat


def _comfort_report(args, vehicle, road, speed: float, r: _MethodResult) -> tuple[dict, Any]:
    """The ``--json`` report of one method's result (its keys in their order), and the
    lift-off warning line (or None)."""
    import numpy as np

    from .._comfort.metrics import griffin_assessment
    from .._response.lift_off import (
        lift_off_probability,
        lift_off_warning,
        travel_exceedance_probability,
    )
    from .._vehicle.vehicle import has_nonlinear

    out: dict[str, Any] = {
        "road": args.road,
        "speed_kmh": args.speed_kmh,
        "tracks": args.tracks,
        "method": args.method,
    }
    if has_nonlinear(vehicle):  # which model the numbers come from
        out["solver"] = "linearised" if args.method == "frequency" else "nonlinear"
    seat, head, floor = r.seat, r.head, r.floor
    whole_body, f_res, f_seat = _comfort_seat_head(args, vehicle, road, speed, r)
    ratio = r.force / r.static
    p_lift = np.asarray(lift_off_probability(ratio), dtype=float)
    travel_p = None
    if args.travel is not None:
        travel_p = np.asarray(travel_exceedance_probability(r.defl, args.travel)).tolist()
    out.update(
        seat=seat,
        head=head,
        floor=floor,
        suspension_deflection_rms_m=r.defl.tolist(),
        tyre_force_rms_n=r.force.tolist(),
        static_tyre_load_n=r.static.tolist(),
        tyre_load_ratio=ratio.tolist(),
        lift_off_probability=p_lift.tolist(),
        travel_m=args.travel,
        travel_exceedance_probability=travel_p,
        **r.time_extra,
        seat_frequency_hz=f_seat,
        griffin=griffin_assessment(seat["aw"], f_res),
        **whole_body,
    )
    if vehicle.occupants:  # issue 16 item 3: comfort of each extra occupant
        out["occupants"] = _comfort_occupants(args, vehicle, road, speed, r)
    if r.time_extra:
        warn = lift_off_warning(  # the time method simulates a nonlinear vehicle as one
            r.time_extra["lift_off_fraction"], what="time", linear=not has_nonlinear(vehicle)
        )
    else:
        warn = lift_off_warning(p_lift, what="probability")
    return out, warn


def _comfort_occupants(args, vehicle, road, speed: float, r: _MethodResult) -> list:
    """Each extra occupant's comfort, from the method's own numbers (issue 16 item 3)."""
    import numpy as np

    from .._response.whole_body import occupant_comfort, occupant_comfort_time

    if r.resp is None:
        return occupant_comfort(vehicle, road, speed=speed)
    signals = {c: np.asarray(r.resp[c]) for c in r.resp.names}
    return occupant_comfort_time(vehicle, signals, args.dt, r.keep)


def _comfort_plots(args, vehicle, road, speed: float, out: dict, r: _MethodResult) -> None:
    """``--plot`` (seat transmissibility, tyre lift-off per corner) and ``--seat-card``."""
    if args.plot is not None:
        from .plot import plot_seat_and_lift_off

        plot_seat_and_lift_off(
            vehicle,
            args.plot,
            resonance_hz=out["seat"]["resonance_hz"],
            transmissibility_peak=out["seat"]["transmissibility_peak"],
            lift_off=out.get("lift_off_fraction", out["lift_off_probability"]),
            lift_off_label="fraction of time" if r.time_extra else "Gaussian probability",
            title=f"{args.road} at {args.speed_kmh:g} km/h ({args.tracks} tracks)",
        )
    if args.seat_card:
        _comfort_plot(args, vehicle, road, speed, out, r.resp, r.keep)


def _corners(values, fmt: str, scale: float = 1.0, unit: str = "") -> str:
    """Four per-corner values, one format, space-separated."""
    return " ".join(f"{scale * v:{fmt}}{unit}" for v in values)


def _print_comfort_parts(out: dict) -> None:
    """The seat, head and floor lines of the text report."""
    seat = out["seat"]
    for name in ("seat", "head", "floor"):
        part = out[name]
        line = f"  {name:<5} a_w {part['aw']:.4g} m/s^2"
        if name == "seat":
            also = [b for b in part["bands"] if b != part["band"]]
            line += f": {part['band']}" + (f" (overlaps: {', '.join(also)})" if also else "")
        elif name == "head":
            line += " (a body response: ISO 2631-1 evaluates the seat, so no Annex C verdict)"
        else:
            line += f" (seat attachment point); SEAT = seat / floor = {seat['seat_factor']:.3g}"
        if "vdv" in part and name != "floor":
            line += (
                f"; VDV {part['vdv']:.4g} m/s^1.75, MTVV {part['mtvv']:.4g} m/s^2, crest factor "
                f"{part['crest_factor']:.3g}"
                + ("" if part["basic_method_adequate"] else " (a_w alone underestimates: 6.3)")
            )
        print(line)


def _print_comfort(args, out: dict, warn) -> None:
    """The text report of ``comfort`` (without ``--json``)."""
    seat = out["seat"]
    f_res, f_seat = seat["resonance_hz"], out["seat_frequency_hz"]
    print(
        f"Comfort on {args.road} at {args.speed_kmh:g} km/h ({args.tracks} tracks, "
        f"{args.method} method); ISO 2631-1 Wk-weighted"
    )
    if out.get("solver") == "nonlinear":
        print("  nonlinear solver: bump/rebound stops, lift-off, damper tables, semi-active")
    _print_comfort_parts(out)
    print(
        f"  occupied seat: resonance {f_res:.3g} Hz, floor-to-seat transmissibility "
        f"{seat['transmissibility_peak']:.3g} there (the {f_seat:.3g} Hz 'seat' mode is the "
        "seat pan alone)"
    )
    defl = out["suspension_deflection_rms_m"]
    print("  suspension deflection r.m.s. (mm, corners 1-4): " + _corners(defl, ".2f", 1e3))
    if args.travel is not None:
        print(
            f"  P(|deflection| > {1e3 * args.travel:g} mm) (corners 1-4): "
            + _corners(out["travel_exceedance_probability"], ".3g", 100, " %")
        )
    ratio = _corners(out["tyre_load_ratio"], ".3f")
    print("  dynamic tyre load / static (corners 1-4): " + ratio)
    p_lift = _corners(out["lift_off_probability"], ".3g", 100, " %")
    print("  tyre lift-off, Gaussian probability (corners 1-4): " + p_lift)
    if "lift_off_fraction" in out:
        print(
            "  tyre in tension, fraction of time (corners 1-4): "
            + _corners(out["lift_off_fraction"], ".3g", 100, " %")
            + "; least tyre load (N): "
            + _corners(out["min_tyre_load_n"], ".0f")
        )
    _print_seat_axes(seat, out)
    for occ in out.get("occupants", ()):
        s_ = occ["seat"]
        print(
            f"  {occ['name']} ({occ['body']} body): seat a_w {s_['aw']:.4g} m/s^2: {s_['band']}; "
            f"total value {s_['total_value']:.4g} m/s^2 (x {s_['aw_x']:.3g}, y {s_['aw_y']:.3g}); "
            f"head a_w {occ['head']['aw']:.4g} m/s^2; seat resonance {s_['resonance_hz']:.3g} Hz"
        )
    g = out["griffin"]
    print(
        f"  Griffin: seat a_w {'within' if g['within_24h_band'] else 'above'} the 0.1-0.45 m/s^2 "
        f"24 h band; occupied-seat resonance {f_res:.3g} Hz "
        f"{'inside' if g['seat_frequency_amplifies'] else 'outside'} the amplifying 0.5-4 Hz"
    )
    if warn:  # on stderr, as with --json: stdout is the report
        print(f"ride-jax comfort: {warn}", file=sys.stderr)
    if args.plot is not None:
        print(f"  wrote {args.plot}")


def _cmd_comfort(args: argparse.Namespace) -> int:
    """``ride-jax comfort``: one method's numbers, their report, the plots, JSON or text."""
    if args.signal is not None:
        return _cmd_comfort_signal(args)
    from .._road.roads import for_vehicle, parse_road_spec
    from .._vehicle.vehicle import has_nonlinear

    _check_comfort_args(args)
    vehicle = _vehicle_from_args(args)
    road, seed = parse_road_spec(args.road, tracks=args.tracks)
    _check_seed(seed, f"--road {args.road!r}: the seed")
    road = for_vehicle(road, vehicle)  # isotropic tracks and CRG tyres: this vehicle's track
    _check_design(vehicle)
    speed = args.speed_kmh / 3.6
    if args.method == "frequency":
        if has_nonlinear(vehicle):
            print(
                "note: --method frequency linearises this vehicle (c_susp; bump/rebound stops, "
                "tyre lift-off, damper tables and semi-active damping ignored); --method time "
                "simulates them",
                file=sys.stderr,
            )
        result = _comfort_frequency(args, vehicle, road, speed)
    else:
        result = _comfort_time(args, vehicle, road, speed, seed)
    out, warn = _comfort_report(args, vehicle, road, speed, result)
    _comfort_plots(args, vehicle, road, speed, out, result)
    if args.json:
        _print_json(out)
        if warn:
            print(f"ride-jax comfort: {warn}", file=sys.stderr)
        return 0
    _print_comfort(args, out, warn)
    return 0


def _check_signal_args(args: argparse.Namespace) -> None:
    """``comfort --signal``'s flags (one line each, exit 2): the simulation's own are refused."""
    if args.vehicle is not None or args.set:
        raise ValueError("--signal evaluates a recorded signal: --vehicle and --set do not apply")
    for flag, value in (("--travel", args.travel), ("--seat-card", args.seat_card)):
        if value is not None:
            raise ValueError(f"--signal evaluates a recorded signal: {flag} does not apply")
    _check_exposure_h(args.exposure_h)
    if args.plot is not None:
        from .._io import check_writable_dir

        if not args.plot.lower().endswith(".png"):
            raise ValueError(f"--plot {args.plot!r} must end in .png")
        check_writable_dir(args.plot, what="--plot")


def _cmd_comfort_signal(args: argparse.Namespace) -> int:
    """``ride-jax comfort --signal FILE``: ISO 2631-1 evaluation of a recorded seat acceleration
    (the keys of the time method's ``seat`` and ``exposure``), its plot, JSON or text."""
    from .._comfort.recorded import read_signal, signal_comfort

    _check_signal_args(args)
    t, signals, _ = read_signal(args.signal)
    report = signal_comfort(
        t, **signals, exposure_h=args.exposure_h, source=f"--signal {args.signal!r}"
    )
    out: dict[str, Any] = {"signal": args.signal, "method": "signal", **report}
    if args.plot is not None:
        _signal_plot(args, t, signals, report)
    if args.json:
        _print_json(out)
        return 0
    _print_signal_comfort(args, out)
    return 0


def _signal_plot(args, t, signals: dict, report: dict) -> None:
    """``comfort --signal --plot``: the weighted PSD of each axis and its running r.m.s."""
    import numpy as np
    from scipy.signal import welch

    from .._comfort.exposure import AXIS_WEIGHTINGS
    from .._comfort.metrics import running_rms
    from .._comfort.weighting import weight_signal
    from .plot import plot_signal_comfort

    dt = report["dt_s"]
    curves, running = {}, {}
    for axis, a in signals.items():
        w = np.asarray(weight_signal(a, dt, AXIS_WEIGHTINGS[axis]))
        f, p = welch(w, fs=1.0 / dt, nperseg=min(w.size, int(round(20.0 / dt))))
        curves[axis] = p[1:]
        running[axis] = np.asarray(running_rms(w, dt, weighting=None))
    band = (f[1:] >= 0.1) & (f[1:] <= 80.0)  # ISO 2631-1's band, as the seat card draws it
    psd = (f[1:][band], {k: v[band] for k, v in curves.items()})
    w_len = int(round(1.0 / dt))
    t_run = np.asarray(t)[w_len - 1 :]  # each full 1 s window, at its end
    plot_signal_comfort(
        psd, (t_run, running), report["seat"], args.plot, title=f"recorded {args.signal}"
    )


def _print_signal_comfort(args, out: dict) -> None:
    """The text report of ``comfort --signal``."""
    from .._comfort.exposure import AXIS_WEIGHTINGS

    seat = out["seat"]
    print(
        f"Comfort of the recorded seat acceleration {args.signal} ({', '.join(out['axes'])}; "
        f"{out['duration_s']:.4g} s at {1 / out['dt_s']:.4g} Hz); ISO 2631-1"
    )
    for axis in out["axes"]:
        m = seat if axis == "z" else seat[axis]
        mtvv_exp = out["exposure"]["mtvv_exponential"][axis]
        line = (
            f"  {axis} ({AXIS_WEIGHTINGS[axis]}) a_w {m['aw']:.4g} m/s^2; VDV {m['vdv']:.4g} "
            f"m/s^1.75, MTVV {m['mtvv']:.4g} m/s^2 (exponential {mtvv_exp:.4g}), crest factor "
            f"{m['crest_factor']:.3g}"
            + ("" if m["basic_method_adequate"] else " (a_w alone underestimates: 6.3)")
        )
        if axis == "z":
            line += f": {seat['band']}"
        print(line)
    print(
        f"  total value (6.5, k = 1, 1, 1) {seat['total_value']:.4g} m/s^2: "
        f"{seat['total_value_band']}"
    )
    _print_exposure(out)


def _check_road_segments(args: argparse.Namespace) -> None:
    """``road``'s --segment-m and --out, before the profile is read (one line, exit 2)."""
    import math

    if args.segment_m is not None and not (math.isfinite(args.segment_m) and args.segment_m > 0):
        raise ValueError(f"--segment-m must be > 0 m and finite, got {args.segment_m!r}")
    if args.out is not None:
        from .._io import check_output_file

        if args.segment_m is None:
            raise ValueError("--out writes the IRI segment table: give --segment-m as well")
        check_output_file(args.out, what="--out", suffixes=(".csv",))
        _check_distinct_outputs(**{"--out": args.out, "--plot": args.plot})


def _road_iri(args, measured, x, z) -> dict:
    """``road``'s IRI keys: ``iri_m_per_km`` (and ``iri_sampling``), and with --segment-m
    ``iri_tracks`` and ``iri_segments`` (the table written to --out).

    An equally spaced profile (steps within 0.1 % of the median) is evaluated as before, on the
    resampled, conditioned copy; an irregular one on its measured points, linear between them
    (detrended unless --no-detrend; --highpass-m needs equal spacing and is not applied).
    A profile with one height column (both tracks equal) reports one track."""
    import numpy as np

    from .._io import write_text_atomic
    from .._road.iri import iri, iri_segments
    from .._road.profile import condition_profile

    mx, mz = measured
    steps = np.diff(mx)
    if np.allclose(steps, np.median(steps), rtol=1e-3, atol=0.0):
        px, pz, sampling = x, z, "equally spaced"
    else:
        px, pz = mx, condition_profile(mx, mz, detrend=not args.no_detrend)
        sampling = "irregular: the measured points, linear between them"
    out: dict[str, Any] = {"iri_m_per_km": [float(v) for v in iri(px, pz)]}
    out["iri_sampling"] = sampling
    if args.segment_m is None:
        return out
    one = bool(np.array_equal(mz[:, 0], mz[:, 1]))
    tracks = ["left"] if one else ["left", "right"]
    rows = iri_segments(px, pz[:, :1] if one else pz, args.segment_m)
    out["iri_tracks"] = tracks
    out["iri_segments"] = rows
    if args.out is not None:
        head = "start_m,end_m," + ",".join(
            "iri_m_per_km" if one else f"iri_{t}_m_per_km" for t in tracks
        )
        lines = [head] + [
            ",".join(repr(float(v)) for v in (r["start_m"], r["end_m"], *r["iri_m_per_km"]))
            for r in rows
        ]
        write_text_atomic(args.out, "\n".join(lines) + "\n")
    return out


def _print_iri_segments(out: dict) -> None:
    """The text table of ``road --segment-m``."""
    tracks = out["iri_tracks"]
    print(f"  IRI by segment (m/km, {', '.join(tracks)}; the golden car run once):")
    for r in out["iri_segments"]:
        values = ", ".join(f"{v:.2f}" for v in r["iri_m_per_km"])
        print(f"    {r['start_m']:10.1f}-{r['end_m']:.1f} m: {values}")


def _cmd_road(args: argparse.Namespace) -> int:
    """``ride-jax road``: a measured profile's spatial PSD, ISO 8608 class estimate and IRI."""
    import io

    import numpy as np

    from .._io import check_writable_dir, write_bytes_atomic
    from .._road.profile import (
        check_profile_sampling,
        condition_profile,
        profile_psd,
        resample_profile,
        road_class,
    )
    from .._road.roads import ISO8608_CLASSES, load_profile

    if args.plot:
        if not args.plot.lower().endswith(".png"):
            raise ValueError(f"--plot {args.plot!r} must end in .png")
        check_writable_dir(args.plot, what="--plot")
    _check_road_segments(args)
    profile = load_profile(args.profile)
    x, z = np.asarray(profile.x), np.asarray(profile.z)
    measured = (x, z)  # the IRI of an irregular profile is taken on these points (issue 40)
    dx = float(np.median(np.diff(x))) if args.dx is None else args.dx
    check_profile_sampling(float(x[-1] - x[0]), dx, dx_name="--dx")  # before any allocation
    x, z = resample_profile(x, z, dx)
    hp = args.highpass_m
    if hp is not None and not (np.isfinite(hp) and hp > 2 * dx):  # the flags, not the library's
        raise ValueError(f"--highpass-m must be > 2 x --dx = {2 * dx:.4g} m, got {hp!r}")
    z = condition_profile(x, z, detrend=not args.no_detrend, highpass_wavelength=hp)
    fit = road_class(x, z)
    out: dict[str, Any] = {
        "profile": args.profile,
        "length_m": float(x[-1] - x[0]),
        "dx_m": dx,
        "tracks": ["left", "right"],
        **fit,
    }
    if args.iri or args.segment_m is not None:
        out.update(_road_iri(args, measured, x, z))
    if args.plot:
        import matplotlib.pyplot as plt

        from .plot import draw_iri_along_road

        n, psd = profile_psd(x, z)
        if "iri_segments" in out:  # the PSD above, the IRI along the road below
            fig, (ax, ax_iri) = plt.subplots(2, 1, figsize=(6.5, 8.0))
            draw_iri_along_road(ax_iri, out["iri_segments"], out["iri_tracks"])
        else:
            fig, ax = plt.subplots(figsize=(6.5, 4.5))
        keep = n > 0
        for i, name in enumerate(("left", "right")):
            ax.loglog(n[keep], psd[keep, i], lw=0.8, label=f"{name} track (Welch)")
        band = np.geomspace(*fit["band"], 50)
        for i, name in enumerate(("left", "right")):
            ax.loglog(
                band,
                fit["gd_n0"][i] * (band / 0.1) ** -fit["waviness"][i],
                "--",
                label=f"{name} fit: w = {fit['waviness'][i]:.2f}, class {fit['class'][i]}",
            )
        for cls, g in ISO8608_CLASSES.items():
            if cls in "ABCDEF":
                ax.loglog(band, 2 * g * (band / 0.1) ** -2.0, color="0.8", lw=0.6)
        ax.set_xlabel("spatial frequency n, cycles/m")
        ax.set_ylabel("G_d(n), m^3")
        ax.set_title("Profile PSD and ISO 8608 class bounds (grey: upper bounds A-F)", fontsize=9)
        ax.legend(fontsize=7)
        if "iri_segments" in out:
            fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=120)
        plt.close(fig)
        write_bytes_atomic(args.plot, buf.getvalue())
    if args.json:
        # A flat track has no waviness (any fits its zero PSD): null, without a warning.
        out["waviness"] = [None if w != w else w for w in fit["waviness"]]
        _print_json(out)
    else:
        print(f"Profile {args.profile}: {out['length_m']:.1f} m at dx = {dx:.4g} m")
        for i, name in enumerate(("left", "right")):
            line = (
                f"  {name}: ISO 8608 class {fit['class'][i]} (G_d(n0) = "
                f"{fit['gd_n0_w2'][i]:.3g} m^3 at w = 2; free fit "
                f"{fit['gd_n0'][i]:.3g} m^3, w = {fit['waviness'][i]:.2f})"
                if fit["gd_n0"][i] > 0
                else f"  {name}: ISO 8608 class {fit['class'][i]} (flat: G_d(n0) = 0 m^3)"
            )
            if "iri_m_per_km" in out:
                line += f", IRI {out['iri_m_per_km'][i]:.2f} m/km"
            print(line)
        if "iri_segments" in out:
            _print_iri_segments(out)
    return 0


# The same as ride_jax._road.roads.TRACKS (a test checks): importing _road here would import jax,
# and ``ride-jax --help`` must answer without it (and before jaxlib's log level is set).
def _read_histories(path: str) -> dict:
    """Columns of a CSV (a header row of names) or NPZ file, as float arrays."""
    import io
    from pathlib import Path

    import numpy as np

    from .._io import read_input_bytes

    raw = read_input_bytes(path, what="--data")
    if Path(path).suffix.lower() == ".npz":
        try:
            with np.load(io.BytesIO(raw), allow_pickle=False) as z:
                return {k: np.asarray(z[k], dtype=float).ravel() for k in z.files}
        except (OSError, ValueError) as err:
            raise ValueError(f"--data {path!r} is not a readable NPZ file: {err}") from None
    text = raw.decode("utf-8", errors="replace")
    header = text.split("\n", 1)[0].strip().lstrip("#").strip()
    names = [h.strip() for h in header.split(",")]
    try:
        table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as err:
        raise ValueError(f"--data {path!r}: {_one_line(err)}") from None
    if table.shape[1] != len(names):
        raise ValueError(
            f"--data {path!r}: the header names {len(names)} columns, the rows hold "
            f"{table.shape[1]}"
        )
    return {name: table[:, i] for i, name in enumerate(names)}


def _fit_inputs(args: argparse.Namespace, vehicle) -> dict:
    """The measured channels, times and wheel inputs ``fit`` needs, from ``--data``."""
    import numpy as np

    from .._model.assembly import channel_names

    columns = _read_histories(args.data)
    if "t" not in columns:
        raise ValueError(f"--data {args.data!r} has no column t (time, s)")
    t = columns["t"]
    if args.duration is not None:
        _check_seconds("duration", args.duration)
        keep = t <= args.duration * (1 + 1e-12)
        columns = {k: v[keep] for k, v in columns.items()}
        t = columns["t"]
    if len(t) > 1 and args.dt is not None:
        _check_seconds("dt", args.dt)
        step = float(np.mean(np.diff(t)))
        if abs(step - args.dt) > 1e-6 * args.dt:
            raise ValueError(
                f"--dt {args.dt:g} s differs from the step of --data {args.data!r} ({step:g} s)"
            )
    known = channel_names(vehicle)
    if args.channels:
        chosen = [c.strip() for c in args.channels.split(",") if c.strip()]
        for c in chosen:
            if c not in columns:
                raise ValueError(f"--channels: {c!r} is not a column of --data {args.data!r}")
    else:  # every channel the file holds that moves (a zero column has no r.m.s. to scale by)
        chosen = [c for c in columns if c in known and np.any(columns[c] != 0)]
        if not chosen:
            raise ValueError(
                f"--data {args.data!r} holds no channel column; name any of {', '.join(known)}"
            )
    wheels = [f"road_{i}" for i in range(1, 5)]
    from_file = args.road is None and all(w in columns for w in wheels)
    return {
        "measured": {c: columns[c] for c in chosen},
        "t": t,
        "wheel_inputs": np.stack([columns[w] for w in wheels], 1) if from_file else None,
    }


def _parse_weights(items: Sequence[str]) -> dict:
    weights = {}
    for text in items:
        for part in text.split(","):
            name, sep, value = part.partition("=")
            if not sep:
                raise ValueError(f"--weights takes CHANNEL=W[,CHANNEL=W], got {part!r}")
            try:
                weights[name.strip()] = float(value)
            except ValueError:
                raise ValueError(f"--weights {part!r}: W must be a number") from None
    return weights


def _cmd_fit(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from .._design.fit import fit
    from .._design.space import parse_parameter
    from .._io import check_output_file
    from .._road.roads import for_vehicle, parse_road_spec
    from .._vehicle.vehicle import save_vehicle

    out = check_output_file(args.out, what="--out", suffixes=(".toml", ".json"))
    if args.plot:
        check_output_file(args.plot, what="--plot", suffixes=(".png",))
    _check_distinct_outputs(**{"--out": out, "--plot": args.plot})
    if not args.vary:
        raise ValueError("--vary NAME=LO:HI[:log] is required (repeatable)")
    vary = [parse_parameter(text, default_scale="") for text in args.vary]
    if args.max_steps < 1:
        raise ValueError(f"--max-steps must be >= 1, got {args.max_steps}")
    _check_speed_kmh(args.speed_kmh)
    t_start = 0.0 if args.t_start is None else args.t_start
    _check_seconds("t-start", t_start, zero=True)
    vehicle = _vehicle_from_args(args)
    _check_design(vehicle)
    data = _fit_inputs(args, vehicle)
    road = key = None
    if data["wheel_inputs"] is None:
        import jax

        road, seed = parse_road_spec(args.road or "sine", tracks=args.tracks)
        _check_seed(seed, f"--road {args.road!r}: the seed")
        road = for_vehicle(road, vehicle)
        key = jax.random.key(seed)
    dt = float(np.mean(np.diff(data["t"]))) if len(data["t"]) > 1 else 0.0
    if dt > 0:
        _warn_coarse_dt(vehicle, dt)
    clock = {"n": 0, "last": time.perf_counter(), "start": time.perf_counter()}

    def progress(cost) -> None:  # at most one line every 2 s
        clock["n"] += 1
        now = time.perf_counter()
        if now - clock["last"] >= 2.0:
            clock["last"] = now
            print(
                f"[fit] {clock['n']} evaluations, cost {float(cost):.6g}, "
                f"{now - clock['start']:.1f} s",
                file=sys.stderr,
            )

    result = _quiet_coarse(
        fit,
        data["measured"],
        vary,
        t=data["t"],
        vehicle=vehicle,
        road=road,
        speed=args.speed_kmh / 3.6 if road is not None else None,
        key=key,
        wheel_inputs=data["wheel_inputs"],
        t_start=t_start,
        weights=_parse_weights(args.weights),
        max_steps=args.max_steps,
        progress=None if args.quiet or args.json else progress,
    )
    if not all(np.isfinite(v) for v in result.estimates.values()):
        raise ValueError("the fit's estimates are not finite; check the data, road and bounds")
    save_vehicle(result.vehicle, out)
    written = [str(out)]
    if args.plot:
        from .plot import plot_fit

        written.append(str(plot_fit(result, args.plot)))
    for line in result.warnings:
        print(f"ride-jax fit: warning: {line}", file=sys.stderr)
    if args.json:
        _print_json(
            {
                "estimates": result.estimates,
                "std_errors": result.std_errors,
                "correlation": np.asarray(result.correlation).tolist(),
                "names": list(result.names),
                "residual_rms": result.residual_rms,
                "converged": result.converged,
                "reason": result.reason,
                "steps": result.steps,
                "warnings": list(result.warnings),
                "written": written,
            }
        )
    else:
        print(f"{'parameter':<20} {'estimate':>12} {'std. error':>12}")
        for name in result.names:
            est, se = result.estimates[name], result.std_errors[name]
            print(f"{name:<20} {est:>12.6g} {se:>12.3g}")
        rms = result.residual_rms
        print("residual r.m.s.: " + ", ".join(f"{c} {v:.4g}" for c, v in rms.items()))
        state = "converged" if result.converged else f"NOT converged ({result.reason})"
        print(f"{state} in {result.steps} steps; wrote {', '.join(written)}")
    return 0


TRACKS = ("identical", "independent", "coherent", "isotropic")

# The flags several commands share, each defined once. A command's table below names a flag and
# may override its keywords (its default, its help text); a flag not named here is spelled out
# in full in its command's table.
_SHARED_FLAGS: dict[str, dict[str, Any]] = {
    "--vehicle": {
        "metavar": "FILE",
        "help": "vehicle file (.toml or .json); default: the paper's vehicle",
    },
    "--set": {
        "metavar": "NAME=VALUE",
        "action": "append",
        "default": [],
        "help": "change one vehicle field (repeatable); VALUE is a number, or four "
        "comma-separated numbers for a per-corner field",
    },
    "--road": {"metavar": "SPEC"},
    "--tracks": {
        "choices": TRACKS,
        "default": "isotropic",
        "help": "left/right tracks of an ISO 8608 road (default isotropic: Dodds & Robson's "
        "isotropic road seen by this vehicle's track width, the physically realistic choice; "
        "identical is the standard tuning problem's; coherent is an ad hoc exp(-n/0.2) model)",
    },
    "--speed-kmh": {"type": float, "default": 80.0, "help": "speed, km/h (default 80)"},
    "--duration": {"type": float},
    "--dt": {"type": float},
    "--t-start": {"type": float},
    "--problem": {"metavar": "FILE"},
    "--vary": {"action": "append"},
    "--out": {},
    "--plot": {"metavar": "FILE.png"},
    "--json": {"action": "store_true"},
    "--quiet": {"action": "store_true"},
}

_VEHICLE = ("--vehicle", "--set")  # every command that builds a vehicle takes both
_STORE_TRUE = {"action": "store_true", "metavar": None}  # a --plot switch, not a file name

_ROAD_SPECS = (
    "sine[:AMPLITUDE_M:FREQ_HZ], iso8608:CLASS[:SEED], bump:HEIGHT_M:LENGTH_M, "
    "pothole:DEPTH_M:LENGTH_M, step:HEIGHT_M, profile:FILE or crg:FILE (OpenCRG) "
    "(default: the paper's sine)"
)
_OUT_CSV = (
    ".csv (columns t,head_acc,body_acc,seat_acc,bounce,pitch,roll, then the other "
    "channels and road_1..4; SI units) or .npz"
)
_SWEEP_METRICS = (
    "comma-separated metrics (default: seat_aw, head_aw, comfort, susp_defl_rms, "
    "tyre_load_ratio, frequencies, comfort_band, feasible; also seat_aw_x, seat_aw_y, "
    "seat_aw_z, seat_total_value; <channel>_rms/_peak run in time)"
)
_OPTIMISE_DESCRIPTION = (
    "Tune suspension and seat against the comfort bands. Exit status: 0 a "
    "feasible design was found, 3 no start met every constraint (the least-violating "
    "design is still written), 2 bad input, 130 interrupted or 143 terminated (nothing "
    "written)."
)


def _flag(name: str, help: str | None = None, **keywords: Any) -> tuple[str, dict[str, Any]]:
    """A row of a command's flags: ``name`` with keywords over its shared ones (if any)."""
    return name, ({"help": help} if help is not None else {}) | keywords


# One row a command: its name, what ``add_parser`` takes (help, description), the function it
# runs, and its flags in the order ``--help`` lists them: a shared flag by name, or a
# :func:`_flag` that overrides a shared flag's keywords or, for a flag of its own, gives them all.
_COMMANDS: tuple[tuple[str, dict[str, str], Any, tuple], ...] = (
    (
        "modes",
        {"help": "natural frequencies, damping ratios and mode labels"},
        _cmd_modes,
        (*_VEHICLE, _flag("--json", "print JSON instead of a table")),
    ),
    (
        "reproduce",
        {"help": "the paper's tables and figures beside ride_jax's"},
        _cmd_reproduce,
        (
            *_VEHICLE,
            _flag(
                "--out",
                "output folder (default: ride_jax_results)",
                metavar="DIR",
                default="ride_jax_results",
            ),
            _flag("--json", "print the results as JSON"),
        ),
    ),
    (
        "simulate",
        {"help": "time histories on a road (CSV or NPZ, optional PNG)"},
        _cmd_simulate,
        (
            *_VEHICLE,
            _flag("--road", _ROAD_SPECS, default="sine"),
            "--tracks",
            "--speed-kmh",
            _flag("--duration", "simulated time, s (default 30)", default=30.0),
            _flag("--dt", "time step, s (default 0.001)", default=0.001),
            _flag("--out", _OUT_CSV, default="response.csv", metavar="FILE"),
            _flag(
                "--plot",
                "also write FILE.png (a vehicle with nonlinear elements: stop forces and lift-off)",
                **_STORE_TRUE,
            ),
            _flag(
                "--damper-plot",
                "also write the damper force-velocity curves (tables, semi-active band, c_susp)",
                metavar="FILE.png",
            ),
        ),
    ),
    (
        "sweep",
        {"help": "evaluate a sampled design space (one CSV row per design)"},
        _cmd_sweep,
        (
            *_VEHICLE,
            _flag("--n", "number of designs (grid: m^d <= N)", type=int, required=True),
            _flag(
                "--vary",
                "a varied vehicle field (repeatable); per-corner fields take _front, _rear or "
                "_1.._4 for some corners",
                metavar="NAME=LO:HI[:log]",
                default=[],
            ),
            _flag("--method", choices=["lhs", "sobol", "halton", "random", "grid"], default="lhs"),
            _flag("--seed", "sampling seed (default 0)", type=int, default=0),
            _flag("--road", "road (default iso8608:C)", default="iso8608:C"),
            "--tracks",
            "--speed-kmh",
            _flag("--metrics", _SWEEP_METRICS, metavar="M1,M2"),
            _flag("--problem", "design problem file for 'feasible'"),
            _flag("--duration", "time-domain run, s", default=10.0),
            _flag("--dt", "time-domain step, s", default=0.002),
            _flag("--t-start", "time-domain statistics from, s", default=1.0),
            _flag("--chunk", "designs per chunk (default: ride_jax.evaluate's)", type=int),
            _flag("--out", ".csv or .npz", default="sweep.csv", metavar="FILE"),
            _flag("--plot", "also write FILE.png (comfort vs grip)", **_STORE_TRUE),
            _flag("--quiet", "no progress bar"),
            _flag("--json", "print the summary as JSON"),
        ),
    ),
    (
        "road",
        {"help": "a measured profile: spatial PSD, ISO 8608 class, IRI"},
        _cmd_road,
        (
            _flag(
                "--profile",
                ".csv (x,z or x,z_left,z_right) or .npz (x, z), SI units",
                required=True,
                metavar="FILE",
            ),
            _flag("--dx", "resampling step, m (default: median)", type=float, metavar="M"),
            _flag("--no-detrend", "keep the least-squares line", action="store_true"),
            _flag(
                "--highpass-m",
                "zero-phase Butterworth high-pass, cut-off wavelength L m",
                type=float,
                metavar="L",
            ),
            _flag(
                "--iri",
                "International Roughness Index per track (ASTM E1926 golden car)",
                action="store_true",
            ),
            _flag(
                "--segment-m",
                "IRI of consecutive segments of L m from the first sample (implies --iri; the "
                "golden car runs once over the whole profile)",
                type=float,
                metavar="L",
            ),
            _flag(
                "--out",
                "with --segment-m: write the segment table (start_m, end_m, IRI per track)",
                metavar="FILE.csv",
            ),
            _flag(
                "--plot",
                "write the PSD with the fit and class bounds (with --segment-m, and the IRI "
                "along the road)",
            ),
            _flag("--json", "print JSON instead of text"),
        ),
    ),
    (
        "comfort",
        {"help": "ISO 2631-1 comfort of seat and head on a road"},
        _cmd_comfort,
        (
            _flag(
                "--signal",
                "evaluate a recorded seat acceleration instead of a simulation: .csv or .npz "
                "with t (s) and any of x, y, z (m/s^2); takes --exposure-h, --plot, --json",
                metavar="FILE",
            ),
            *_VEHICLE,
            _flag(
                "--road",
                "iso8608:CLASS[:SEED] (default iso8608:C, geometric mean); other road specs "
                "(sine, bump, pothole, step, profile) with --method time",
                default="iso8608:C",
            ),
            "--tracks",
            "--speed-kmh",
            _flag(
                "--method",
                "frequency: exact stationary response (default); time: simulate and add VDV, "
                "MTVV and crest factor",
                choices=["frequency", "time"],
                default="frequency",
            ),
            _flag("--duration", "time method: run, s (default 60)", default=60.0),
            _flag("--dt", "time method: step, s (default 0.002)", default=0.002),
            _flag("--t-start", "time method: evaluate from, s (default 5)", default=5.0),
            _flag(
                "--travel",
                "suspension working space each way from static, m: adds the Gaussian "
                "probability that |deflection| exceeds it, per corner",
                type=float,
                metavar="M",
            ),
            _flag("--plot", "write the seat transmissibility and the tyre lift-off per corner"),
            _flag(
                "--exposure-h",
                "daily exposure time for A(8), VDV (EU 2002/44/EC), ISO 2631-1 Annex B and the "
                "motion sickness dose, h (0-24, default 8)",
                type=float,
                default=8.0,
                metavar="H",
            ),
            _flag(
                "--seat-card",
                "write the per-axis weighted seat PSD and the seat-comfort card",
                metavar="FILE.png",
            ),
            _flag(
                "--json",
                "print JSON instead of text (head.band and head.bands are null: the head a_w is "
                "a body response, not an ISO 2631-1 evaluation position)",
            ),
        ),
    ),
    (
        "optimise",
        {
            "help": "tune suspension and seat against the comfort bands",
            "description": _OPTIMISE_DESCRIPTION,
        },
        _cmd_optimise,
        (
            *_VEHICLE,
            _flag("--problem", "design problem (.toml or .json)"),
            _flag(
                "--road",
                "iso8608:CLASS; with --domain time any road (bump:..., crg:FILE, profile:FILE) "
                "(default: the problem's road)",
            ),
            _flag("--speed-kmh", "speed (default: the problem's)", default=None, metavar="V"),
            _flag(
                "--domain",
                "frequency (stationary, ISO 8608 roads) or time (simulated, any road) "
                "(default: the problem's)",
                choices=("frequency", "time"),
            ),
            _flag("--duration", "time domain: run, s", metavar="S"),
            _flag("--dt", "time domain: step, s", metavar="S"),
            _flag("--t-start", "time domain: statistics from, s", metavar="S"),
            _flag(
                "--vary",
                "design variables, comma-separated or repeated: NAME (k_susp, k_susp_front, "
                "k_susp_1; known bounds or [0.5, 2] x the base value) or NAME=LO:HI[:log] as in "
                "sweep",
                metavar="NAMES",
            ),
            _flag("--starts", "starts (default 8)", type=int, default=8, metavar="N"),
            _flag("--method", choices=("lbfgs", "adam"), default="lbfgs"),
            _flag("--out", "output folder", metavar="DIR", default="ride_jax_optimise"),
            _flag("--json", "print the result as JSON"),
            _flag("--quiet", "no progress lines on stderr"),
        ),
    ),
    (
        "fit",
        {
            "help": "estimate vehicle parameters from measured time histories (least squares)",
            "description": "Calibrate the model: the --vary parameters that make the simulated "
            "channels match the measured ones (Levenberg-Marquardt), with standard errors, "
            "correlations and the fitted vehicle file.",
        },
        _cmd_fit,
        (
            *_VEHICLE,
            _flag(
                "--data",
                "measured histories, .csv (header row) or .npz: t (s, equally spaced from 0) and "
                "channels named as simulate writes them; road_1..road_4 (m) are the wheel inputs "
                "unless --road is given",
                metavar="FILE",
                required=True,
            ),
            _flag(
                "--vary",
                "a fitted vehicle field with its bounds (repeatable; log scale where LO > 0)",
                metavar="NAME=LO:HI[:log]",
                default=[],
            ),
            _flag(
                "--channels",
                "channels fitted (default: every channel of --data that moves)",
                metavar="C1,C2",
            ),
            _flag(
                "--weights",
                "residual weights replacing 1/r.m.s. (repeatable)",
                metavar="CHANNEL=W",
                action="append",
                default=[],
            ),
            _flag(
                "--road",
                _ROAD_SPECS.replace(
                    "(default: the paper's sine)", "(default: road_1..4 of --data, else sine)"
                ),
            ),
            "--tracks",
            "--speed-kmh",
            _flag("--duration", "fit the record up to this time, s (default: all of it)"),
            _flag("--dt", "time step, s (default and check: the step of --data)"),
            _flag("--t-start", "residuals from this time on, s (default 0)"),
            _flag(
                "--max-steps",
                "Levenberg-Marquardt steps at most (default 100)",
                type=int,
                default=100,
            ),
            _flag(
                "--out",
                "fitted vehicle file (.toml or .json)",
                default="fitted_vehicle.toml",
                metavar="FILE",
            ),
            _flag("--plot", "also write measured against fitted histories"),
            _flag("--json", "print the result as JSON"),
            _flag("--quiet", "no progress lines on stderr"),
        ),
    ),
)


def _add_flag(parser: argparse.ArgumentParser, flag: str | tuple[str, dict[str, Any]]) -> None:
    name, overrides = (flag, {}) if isinstance(flag, str) else flag
    keywords = {**_SHARED_FLAGS.get(name, {}), **overrides}
    if keywords.get("metavar", "") is None:  # a switch (store_true) takes no metavar
        del keywords["metavar"]
    parser.add_argument(name, **keywords)


def build_parser() -> argparse.ArgumentParser:
    """The ``ride-jax`` parser, one subcommand per row of :data:`_COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="ride-jax",
        description="Vehicle ride comfort with a 10-DOF full-car model and a seated driver.",
        epilog="Exit statuses: 0 success; 2 bad input (one line on stderr, nothing written); "
        "3 optimise found no feasible design; 130 interrupted (Ctrl-C), 143 terminated "
        "(SIGTERM), nothing written; "
        "1 an unexpected error.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, about, func, flags in _COMMANDS:
        p = sub.add_parser(name, **about)
        for flag in flags:
            _add_flag(p, flag)
        p.set_defaults(func=func)
    return parser


EXIT_OK = 0
EXIT_ERROR = 1  # an unexpected failure (a bug): traceback on stderr
EXIT_USAGE = 2  # bad input: one line on stderr, nothing written
EXIT_INFEASIBLE = 3  # optimise finished, but its best design violates a constraint
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT), nothing written
EXIT_TERMINATED = 143  # SIGTERM (128 + 15: timeout, docker stop, CI), nothing written


_COMMAND = ["ride-jax"]  # the prefix of the "interrupted" line, once the command is known


def _interrupted(signum=None, frame=None) -> None:
    """SIGINT and SIGTERM handler: remove every uncommitted output, print one line, exit at
    once with 130 (SIGINT) or 143 (SIGTERM); exit 0 if the command's outputs were already
    committed (its work is done: the signal came as it was finishing).

    ``os._exit`` skips unwinding through jaxlib's threads (whose teardown mid-compilation is what
    segfaulted) and every ``finally``; ``_io.discard_outputs`` has already removed what those
    would have.
    """
    import os
    import signal

    from .._io import discard_outputs, outputs_committed

    discard_outputs()  # waits for a commit in progress, then removes what is not committed
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    if outputs_committed():
        os._exit(EXIT_OK)
    terminated = signum == signal.SIGTERM
    with contextlib.suppress(Exception):
        word = "terminated" if terminated else "interrupted"
        print(f"{_COMMAND[0]}: {word}", file=sys.stderr, flush=True)
    os._exit(EXIT_TERMINATED if terminated else EXIT_INTERRUPTED)


def _run_interruptibly(func, args: argparse.Namespace) -> int:
    """Run ``func(args)`` in one output transaction, so that Ctrl-C ends it at once and cleanly.

    The work runs in a worker thread and the main thread waits for it. Python runs signal
    handlers only in the main thread and only between bytecodes, so a SIGINT that lands while
    the worker is inside XLA (compiling for 20 s, say) is still handled at once by the waiting
    main thread (:func:`_interrupted`).
    """
    import threading

    from .._io import output_transaction

    result: dict[str, Any] = {}

    def work() -> None:
        try:
            with output_transaction():
                result["status"] = func(args)
        except BaseException as err:  # handed to the main thread
            result["error"] = err

    if threading.current_thread() is not threading.main_thread():
        with output_transaction():  # no signals here (an embedding program's thread)
            return func(args)
    worker = threading.Thread(target=work, name="ride-jax-work", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.2)  # a short wait keeps the main thread responsive to signals
    if "error" in result:
        raise result["error"]
    return result["status"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ride-jax`` console script; returns the exit status.

    Exit statuses: 0 success, 2 bad input (one line on stderr, nothing written), 3 ``optimise``
    found no feasible design, 130 interrupted (Ctrl-C) and 143 terminated (SIGTERM), nothing
    written, 1 an unexpected error.
    """
    import signal
    import threading

    # First of all, so that a Ctrl-C while jax is imported is handled too.
    in_main_thread = threading.current_thread() is threading.main_thread()
    signals = (signal.SIGINT, signal.SIGTERM)
    previous = [signal.signal(s, _interrupted) for s in signals] if in_main_thread else []
    try:
        return _main(argv)
    finally:
        for sig, handler in zip(signals, previous, strict=False):
            signal.signal(sig, handler)


def _main(argv: Sequence[str] | None) -> int:
    # Before anything imports jax (building the parser must not): jaxlib < 0.12 reads its C++
    # log level once, when it is loaded.
    if compilation_cache_dir() is not None:
        quiet_cache_load_log()
    set_xla_cpu_flags()  # the command line's compiler choice (ride_jax/_app/xla_cpu.py)
    parser = build_parser()
    args = parser.parse_args(argv)
    _COMMAND[0] = f"ride-jax {args.command}"
    try:
        _setup_runtime(args.command)
        return _run_interruptibly(args.func, args)
    except (ValueError, OSError) as err:
        print(f"ride-jax {args.command}: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE
    except OverflowError as err:
        print(f"ride-jax {args.command}: error: a number is too large: {err}", file=sys.stderr)
        return EXIT_USAGE


# The commands that evaluate a batch: on a CPU they shard it over one jax device per core.
BATCH_COMMANDS = ("sweep",)


def _setup_runtime(command: str) -> None:
    # jax is imported only now, so --help answers without it.
    import logging
    import warnings

    import jax

    jax.config.update("jax_enable_x64", True)  # the command line works in float64
    if command in BATCH_COMMANDS:  # before jax's backend starts (ride_jax._design.batch)
        from .._design.batch import request_cpu_devices

        request_cpu_devices()
    enable_compilation_cache()  # compile once per machine, not once per call
    cache.install()  # the library's programs through the cache, with one-design options
    # numpy's "invalid value" and similar warnings would print a Python source line; a command
    # reports non-finite results itself, in one line.
    warnings.showwarning = _show_warning
    logging.getLogger("jax").setLevel(logging.ERROR)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"ride-jax: warning: {_one_line(message)}", file=sys.stderr)


def _one_line(err: object) -> str:
    text = " ".join(str(err).split())
    if isinstance(err, OSError) and err.strerror and err.filename:
        text = f"{err.filename}: {err.strerror}"
    return text


if __name__ == "__main__":
    sys.exit(main())
