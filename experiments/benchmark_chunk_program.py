"""The sweep's chunk program by sub-chunk size: interleaved in one process, relative timings.

Builds ``ride_jax._design.batch._program`` (the jitted, sharded chunk program of ``ride-jax
sweep``) once per sub-chunk size for three cases (seat and head a_w on identical and on
isotropic tracks, and the default table with ``feasible``), then calls every program in turn
``--repeats`` times on one chunk of 2 048 designs (``--vary k_susp=8000:60000:log --vary
c_seat=50:2000:log``, as ``benchmark_defaults.py``), so a machine whose speed drifts slows them
alike. Prints each median and its ratio to the first size::

    python experiments/benchmark_chunk_program.py [--sizes 8,16,32,64] [--repeats 5] [--split]

``--split`` adds the isotropic a_w with one more metric at a time (the default table's parts:
the suspension and tyre channels, ``seat``, ``frequencies``, ``feasible``), to see what the
table adds to the a_w sweep.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

from ride_jax._app.xla_cpu import set_xla_cpu_flags

set_xla_cpu_flags()  # the command line's XLA option, before jax starts

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from jax.sharding import NamedSharding  # noqa: E402
from jax.sharding import PartitionSpec as P  # noqa: E402

import ride_jax as rj  # noqa: E402
from ride_jax._design import batch as B  # noqa: E402
from ride_jax._design.columns import DEFAULT_METRICS  # noqa: E402
from ride_jax._design.space import parse_parameter  # noqa: E402
from ride_jax._road.roads import for_vehicle  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="8,16,32,64", help="sub-chunk sizes, comma-separated")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--split", action="store_true", help="also the table's parts")
    args = parser.parse_args()
    jax.config.update("jax_enable_x64", True)
    B.request_cpu_devices()
    vehicle = rj.paper_vehicle()
    ranges = [parse_parameter("k_susp=8000:60000:log"), parse_parameter("c_seat=50:2000:log")]
    designs = rj.sample(ranges, 2048, vehicle=vehicle)
    iso = rj.Drive(road=for_vehicle(rj.iso8608_road("C", tracks="isotropic"), vehicle))
    ident = dataclasses.replace(iso, road=rj.iso8608_road("C", tracks="identical"))
    problem = rj.standard_problem().replace(
        scenarios=(rj.Drive(road=iso.road, speed=iso.speed),), vehicle=vehicle
    )
    cases = {
        "identical": (ident, ("seat_aw", "head_aw")),
        "isotropic": (iso, ("seat_aw", "head_aw")),
        "table": (iso, (*DEFAULT_METRICS, "feasible")),
    }
    if args.split:
        aw = ("seat_aw", "head_aw")
        cases["+channels"] = (iso, (*aw, "susp_defl_rms", "tyre_load_ratio"))
        for extra in ("seat", "frequencies", "feasible"):
            cases[f"+{extra}"] = (iso, (*aw, extra))
    ids = tuple(d.id for d in jax.devices())
    leaves, n = B._host_leaves(designs)
    rows = NamedSharding(B._mesh(ids), P("designs"))
    chunk = B._put(B._chunk(leaves, 0, n, n), rows, jax.tree.structure(designs))
    speed = jnp.asarray(iso.speed, dtype=float)
    calls = {}
    for size in (int(s) for s in args.sizes.split(",")):
        B.SUB_CHUNK = size
        for name, (drive, metrics) in cases.items():
            B._program.cache_clear()
            shared = B._shared_scenario(problem, drive) if "feasible" in metrics else None
            prog = B._program("metrics", metrics, (), problem, ids, shared)
            call = calls[size, name] = lambda p=prog, d=drive: jax.block_until_ready(
                p(chunk, d.road, speed)
            )
            call()  # compiles
    times = {key: [] for key in calls}
    for _ in range(args.repeats):
        for key, call in calls.items():
            start = time.perf_counter()
            call()
            times[key].append(time.perf_counter() - start)
    first = min(size for size, _ in calls)
    print(f"{n} designs, {len(ids)} devices, median of {args.repeats} interleaved calls:")
    for (size, name), t in times.items():
        ratio = statistics.median(a / b for a, b in zip(t, times[first, name], strict=True))
        print(f"sub-chunk {size:4d} {name:10s} {statistics.median(t) * 1e3:7.1f} ms  {ratio:.2f}x")


if __name__ == "__main__":
    main()
