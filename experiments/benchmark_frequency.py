"""Benchmark: seat and head Wk-weighted a_w on an ISO 8608 road for many designs.

ride_jax (``jax.jit`` of ``jax.lax.map(ride_jax.stationary_rms, batch_size=--chunk)``: sparse
complex-symmetric solve on the design-adapted grid of ``ride_jax.GRID``; by default chunks of
``ride_jax.evaluate``'s 2048 designs, where a sweep's device takes sub-chunks of
``ride_jax._design.batch.SUB_CHUNK``, which ran alike over many chunks, 34.1 against 34.9 us a
design on
jaxlib 0.12.1, BENCHMARKS.md) against a straightforward
per-design numpy implementation of the same computation: ``numpy.linalg.solve`` of ``K - w^2 M + j
w C`` vectorised over frequencies on a plain log grid, Simpson's rule in ln f. "Same accuracy": the
numpy grid is the smallest of a list of sizes whose worst error on a validation sample (lightly
damped designs included) is no larger than ride_jax's worst error on that sample, both against a 20
000-node numpy reference. numpy gets its M, C, K for free (assembled beforehand by ride_jax), which
favours numpy.

Also reports the cost of the gradient of (seat a_w + head a_w) with respect to every vehicle field
relative to the forward value, over the same designs, each at its own chunk size (``--grad-chunk``,
default 64: reverse mode keeps every residual of a chunk, so it runs best in small chunks, where
the value runs 20-25 % slower than at 2048); the compile time of each
(first call minus the best warm call); XLA's own flop count of the compiled forward program per
design (``cost_analysis``) and the flop rate that makes, against the machine's peak from
``/proc/cpuinfo`` (cores x GHz x double flops per cycle of its widest FMA, two FMA units
assumed; the clock from the model name, else the kernel's ``cpu MHz``).

``--devices D`` (default: what ``ride-jax sweep`` takes, one CPU device per core, at most
``ride_jax._design.batch.MAX_CPU_DEVICES``) also times the value and the gradient sharded over D CPU
devices (``jax.shard_map`` of the same ``lax.map``, each device a D-th of every chunk), against the
same numpy loop: XLA:CPU runs the grid's LAPACK ``eigh`` and its sort on one core, D devices run
D of them side by side. The one-device figures are kept under their old names.

``--occupants`` gives every design two extra occupants (a passenger on the paper's seat and body,
a rear passenger on Boileau-Rakheja's four-mass body: 18 DOFs in all) and still reports the
driver's seat and head; ``--solver dense`` times LAPACK's LU instead of the sparse elimination.

Usage::

    python experiments/benchmark_frequency.py [--designs 10000] [--devices D] [--occupants]
        [--solver S] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import ride_jax as rj  # noqa: E402
from ride_jax._design.batch import DEFAULT_CHUNK, cpu_device_count  # noqa: E402

CHANNELS = ("seat_acc", "head_acc")


def occupants() -> tuple[rj.Occupant, ...]:
    """The extra occupants of ``--occupants`` (those of tests/test_occupants.py); built on call,
    as they start jax's backend, whose device count ``--devices`` sets first."""
    return (
        rj.Occupant(name="passenger", x=0.1, y=-0.45, h=0.05, m_seat=9.0, c_seat=80.0),
        rj.Occupant(name="rear", x=-0.9, y=0.35, h=-0.05, body="boileau-rakheja", k_seat=2.0e4),
    )


def random_designs(n: int, seed: int, spread: float = 0.5, occupants=()) -> rj.Vehicle:
    """A batch of ``n`` designs: stiffness, damping and mass fields scaled by log-uniform factors
    in ``[1 / (1 + spread), 1 + spread]`` around the paper's vehicle (with ``occupants``, the
    same for every design)."""
    rng = np.random.default_rng(seed)
    base = rj.paper_vehicle().replace(occupants=tuple(occupants))
    names = (
        "k_susp c_susp k_tyre k_seat c_seat k_body c_body k_head c_head m_sprung I_roll I_pitch "
        "m_unsprung"
    ).split()
    fields = {}
    for name in rj.FIELD_NAMES:
        value = np.asarray(getattr(base, name), dtype=float)
        if name in names:
            lo, hi = np.log(1 / (1 + spread)), np.log(1 + spread)
            value = value * np.exp(rng.uniform(lo, hi, (n, *value.shape)))
        else:
            value = np.broadcast_to(value, (n, *value.shape)).copy()
        fields[name] = jnp.asarray(value)
    leaves = [fields[name] for name in rj.FIELD_NAMES]
    for o in base.occupants:  # the occupants' leaves follow the vehicle's, batched alike
        leaves += [np.broadcast_to(a, (n, *np.shape(a))) for a in jax.tree.leaves(o)]
    return jax.tree.unflatten(jax.tree.structure(base), leaves)


def _wk_squared_numpy(f: np.ndarray) -> np.ndarray:
    """|Wk|^2 from ISO 2631-1 Table A.2, written independently with numpy polynomials."""
    s = 2j * np.pi * f
    w = {
        k: 2 * np.pi * v
        for k, v in dict(f1=0.4, f2=100.0, f4=12.5, f3=12.5, f5=2.37, f6=3.35).items()
    }
    q = 1 / np.sqrt(2)
    h = s**2 / (s**2 + w["f1"] / q * s + w["f1"] ** 2)
    h = h / (1 + s / (q * w["f2"]) + (s / w["f2"]) ** 2)
    h = h * (1 + s / w["f3"]) / (1 + s / (0.63 * w["f4"]) + (s / w["f4"]) ** 2)
    h = h * (s**2 + w["f5"] / 0.91 * s + w["f5"] ** 2) / (s**2 + w["f6"] / 0.91 * s + w["f6"] ** 2)
    return np.abs(h) ** 2


def numpy_aw(mats, rows, wheelbase, speed, gd_n0, n_nodes):
    """Straightforward per-design numpy: complex solve vectorised over a plain log grid."""
    M, C, K, Kr, Cr = mats
    c_out, d_out = rows
    n_dof = M.shape[-1]
    x = np.linspace(np.log(0.01 * speed), np.log(10.0 * speed), n_nodes + 1)
    f = np.exp(x)
    w = 2 * np.pi * f
    jw = 1j * w[:, None, None]
    Z = K[None] - w[:, None, None] ** 2 * M[None] + jw * C[None]
    e = np.exp(-1j * w * wheelbase / speed)
    u = np.stack([np.ones_like(e), np.ones_like(e), e, e], axis=-1)[:, :, None]  # identical
    q = np.linalg.solve(Z, (Kr[None] + jw * Cr[None]) @ u)
    y = c_out[None, :, :n_dof] @ q + c_out[None, :, n_dof:] @ (jw * q)
    y = y + d_out[None, :, :4] @ u + d_out[None, :, 4:] @ (jw * u)
    n = f / speed
    g = gd_n0 * (n / 0.1) ** -2.0 / speed
    psd = np.abs(y[:, :, 0]) ** 2 * (g * _wk_squared_numpy(f))[:, None]
    h = x[1] - x[0]
    integrand = psd * f[:, None]
    # Composite Simpson in ln f (n_nodes even).
    total = (
        integrand[0] + integrand[-1] + 4 * integrand[1:-1:2].sum(0) + 2 * integrand[2:-1:2].sum(0)
    )
    return np.sqrt(total * h / 3)


def _numpy_inputs(batch: rj.Vehicle):
    idx = [rj.CHANNELS.index(c) for c in CHANNELS]

    def one(v):
        mats, ss = rj.matrices(v), rj.state_space(v)
        return mats, (ss.C[jnp.array(idx)], ss.D[jnp.array(idx)])

    mats, rows = jax.jit(jax.vmap(one))(batch)
    return (
        jax.tree.map(np.asarray, mats),
        jax.tree.map(np.asarray, rows),
        np.asarray(batch.wheelbase),
    )


def _take(tree, i):
    return jax.tree.map(lambda a: a[i], tree)


def _peak_gflops() -> tuple[float | None, str]:
    """Double-precision peak of this machine from /proc/cpuinfo, GFLOP/s, and the CPU model."""
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:
        return None, "unknown"
    lines = text.splitlines()
    model = next((ln.split(":", 1)[1].strip() for ln in lines if "model name" in ln), "")
    flags = next((ln for ln in lines if ln.startswith("flags")), "").split()
    ghz = float(model.rsplit("@", 1)[1].strip().rstrip("GHz")) if "GHz" in model else None
    if ghz is None:  # a model name without its clock ("AMD EPYC"): the clock the kernel reports
        mhz = next((ln.split(":", 1)[1] for ln in lines if ln.startswith("cpu MHz")), None)
        ghz = float(mhz) / 1000 if mhz else None
    lanes = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    if ghz is None:
        return None, model
    return os.cpu_count() * ghz * lanes * 2 * 2, model  # 2 flops per FMA, 2 FMA units


def _timed(fn) -> tuple[float, float]:
    """(wall-clock, process CPU time) of one call, s."""
    w0, c0 = time.perf_counter(), time.process_time()
    jax.block_until_ready(fn())
    return time.perf_counter() - w0, time.process_time() - c0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=10000, help="ride_jax designs (>= 10000)")
    parser.add_argument("--numpy-designs", type=int, default=200, help="designs timed with numpy")
    parser.add_argument("--speed-kmh", type=float, default=80.0)
    parser.add_argument("--road", default="C", help="ISO 8608 class A-H")
    parser.add_argument("--repeats", type=int, default=5, help="timing repeats (best is kept)")
    parser.add_argument(
        "--chunk",
        type=int,
        default=DEFAULT_CHUNK,
        help="designs per vectorised chunk of the value (jax.lax.map batch_size; 0: one vmap over "
        f"all; default {DEFAULT_CHUNK}, the sweep's)",
    )
    parser.add_argument(
        "--grad-chunk", type=int, default=64, help="designs per chunk of the gradient (0: all)"
    )
    parser.add_argument(
        "--occupants", action="store_true", help="two extra occupants in every design (18 DOFs)"
    )
    parser.add_argument(
        "--solver", choices=("sparse", "dense"), default="sparse", help="the linear solve"
    )
    parser.add_argument(
        "--devices",
        type=int,
        default=cpu_device_count(),
        help="CPU devices of the sharded timing (default: one per core, as ride-jax sweep; 1: "
        "none)",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    for name in ("designs", "chunk", "grad_chunk"):
        if getattr(args, name) % args.devices:
            parser.error(f"--{name.replace('_', '-')} must be a multiple of --devices")
    # Before jax's backend starts; the one-device programs run on the first device.
    jax.config.update("jax_num_cpu_devices", args.devices)
    say = (lambda *a: None) if args.json else (lambda *a: print(*a, file=sys.stderr))
    speed = args.speed_kmh / 3.6
    road = rj.iso8608_road(args.road)
    gd = float(road.gd_n0)

    extra = occupants() if args.occupants else ()

    def aw(v):
        return rj.stationary_rms(
            v, road, speed=speed, channels=CHANNELS, weightings="Wk", solver=args.solver
        )

    # --- accuracy: a validation sample, lightly damped designs included -------------------------
    val = random_designs(40, seed=1, spread=1.0, occupants=extra)
    g = rj.GRID  # its nodes: GRID.n_nodes for the paper's ten modes, more with extra DOFs
    n_nodes = g.order * (g.n_base + len(rj.dof_names(val)) * (len(g.offsets) + len(g.span)))
    light = jax.tree.map(lambda a: a, val)
    for name in ("c_susp", "c_seat", "c_body", "c_head"):
        light = light.replace(**{name: getattr(val, name) * 0.35})
    val = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), val, light)
    zeta = np.asarray(jax.vmap(lambda v: jnp.min(rj.modes(v).damping_ratio))(val))
    keep = np.flatnonzero(zeta >= 0.02)
    val = _take(val, keep)
    say(f"validation: {len(keep)} designs, lightest damping ratio {zeta[keep].min():.4f}")
    mats, rows, wb = _numpy_inputs(val)
    ref = np.array(
        [
            numpy_aw(_take(mats, i), _take(rows, i), wb[i], speed, gd, 20000)
            for i in range(len(keep))
        ]
    )
    ours = np.asarray(jax.jit(jax.vmap(aw))(val))
    err_jax = float(np.max(np.abs(ours / ref - 1)))
    n_np, err_np = None, None
    for n in (128, 192, 256, 384, 512, 768, 1024, 1536, 2048, 3072, 4096):
        got = np.array(
            [
                numpy_aw(_take(mats, i), _take(rows, i), wb[i], speed, gd, n)
                for i in range(len(keep))
            ]
        )
        err = float(np.max(np.abs(got / ref - 1)))
        if err <= max(err_jax, 1e-4):
            n_np, err_np = n, err
            break
    if n_np is None:
        n_np, err_np = n, err
    say(f"worst error: ride_jax {err_jax:.2e} ({n_nodes} nodes), numpy {err_np:.2e} ({n_np} nodes)")

    # --- ride_jax throughput --------------------------------------------------------------------
    batch = random_designs(args.designs, seed=0, occupants=extra)
    total_aw = lambda v: jnp.sum(aw(v))  # noqa: E731

    def chunked(f, size):
        return jax.jit((lambda b: jax.lax.map(f, b, batch_size=size)) if size else jax.vmap(f))

    def sharded(f, size):
        """``chunked`` with every chunk split over the devices: each runs a D-th of it."""
        mesh = jax.sharding.Mesh(np.array(jax.devices()[: args.devices]), ("designs",))
        rows = jax.sharding.PartitionSpec("designs")
        per_device = size // args.devices if size else args.designs // args.devices
        local = lambda b: jax.lax.map(f, b, batch_size=per_device)  # noqa: E731
        return jax.jit(jax.shard_map(local, mesh=mesh, in_specs=rows, out_specs=rows))

    fwd, grad = chunked(aw, args.chunk), chunked(jax.grad(total_aw), args.grad_chunk)
    programs = {"fwd": fwd, "grad": grad}
    if args.devices > 1:
        programs["fwd_sharded"] = sharded(aw, args.chunk)
        programs["grad_sharded"] = sharded(jax.grad(total_aw), args.grad_chunk)
    first = {}
    for name, fn in programs.items():
        t0 = time.perf_counter()
        jax.block_until_ready(fn(batch))
        first[name] = time.perf_counter() - t0
    # XLA's flop count of one chunk's program (recomputation included), per design.
    one_chunk = _take(batch, np.arange(args.chunk or args.designs))
    cost = jax.jit(jax.vmap(aw)).lower(one_chunk).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    flops_per_design = float(cost.get("flops", np.nan)) / (args.chunk or args.designs)

    # --- numpy loop -------------------------------------------------------------------------------
    sub = _take(batch, np.arange(args.numpy_designs))
    mats, rows, wb = _numpy_inputs(sub)

    def loop():
        return [
            numpy_aw(_take(mats, i), _take(rows, i), wb[i], speed, gd, n_np)
            for i in range(args.numpy_designs)
        ]

    # Interleaved repeats, best of each: other work on a shared machine hits all three alike.
    runs = {name: (lambda fn=fn: fn(batch)) for name, fn in programs.items()}
    runs["numpy"] = loop
    best = {name: (np.inf, np.inf) for name in runs}
    for _ in range(args.repeats):
        for name, fn in runs.items():
            wall, cpu = _timed(fn)
            best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
    t_fwd, t_grad, t_np = best["fwd"][0], best["grad"][0], best["numpy"][0]
    c_fwd, c_np = best["fwd"][1], best["numpy"][1]
    check = np.array(loop())
    agree = float(np.max(np.abs(check / np.asarray(fwd(batch))[: args.numpy_designs] - 1)))

    peak, cpu_model = _peak_gflops()
    result = {
        "designs": args.designs,
        "ride_jax_designs_per_s": args.designs / t_fwd,
        "numpy_designs_per_s": args.numpy_designs / t_np,
        "ratio_vs_numpy": (args.designs / t_fwd) / (args.numpy_designs / t_np),
        "grad_over_forward": t_grad / t_fwd,
        "ratio_vs_numpy_cpu_time": (c_np / args.numpy_designs) / (c_fwd / args.designs),
        "grad_over_forward_cpu_time": best["grad"][1] / c_fwd,
        "compile_s_forward": first["fwd"] - t_fwd,
        "compile_s_gradient": first["grad"] - t_grad,
        "devices": args.devices,
        "xla_flops_per_design": flops_per_design,
        "achieved_gflops": flops_per_design * args.designs / t_fwd / 1e9,
        "peak_gflops": peak,
        "cpu_model": cpu_model,
        "load_average_1min": os.getloadavg()[0],
        "ride_jax_nodes": n_nodes,
        "numpy_nodes": n_np,
        "worst_error_ride_jax": err_jax,
        "worst_error_numpy": err_np,
        "max_rel_diff_ride_jax_vs_numpy": agree,
        "speed_m_s": speed,
        "road_class": args.road,
        "chunk": args.chunk,
        "grad_chunk": args.grad_chunk,
        "occupants": len(extra),
        "solver": args.solver,
        "cpu_count": os.cpu_count(),
        "jax_version": jax.__version__,
    }
    if args.devices > 1:
        t_sh, c_sh = best["fwd_sharded"]
        result.update(
            sharded_designs_per_s=args.designs / t_sh,
            ratio_vs_numpy_sharded=(args.designs / t_sh) / (args.numpy_designs / t_np),
            ratio_vs_numpy_cpu_time_sharded=(c_np / args.numpy_designs) / (c_sh / args.designs),
            grad_over_forward_sharded=best["grad_sharded"][0] / t_sh,
            max_rel_diff_sharded_vs_one_device=float(
                np.max(
                    np.abs(np.asarray(programs["fwd_sharded"](batch)) / np.asarray(fwd(batch)) - 1)
                )
            ),
        )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key:>32}: {value:.4g}" if isinstance(value, float) else f"{key:>32}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
