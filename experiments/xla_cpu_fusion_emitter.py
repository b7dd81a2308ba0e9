"""Reproducer: jaxlib 0.9's XLA:CPU fusion emitter compiles ride_jax's frequency kernel slowly.

openxla/xla#41173 (downstream jax-ml/jax#35646, #35958): from jaxlib 0.9.1 XLA:CPU emits
fusions through its tiled fusion emitter, whose symbolic tile analysis is slow. ride_jax's
stationary response (an unrolled sparse complex LDL solve of many small fusions) is hit hardest
under ``jacfwd`` x ``vmap``, the optimiser's program. This script compiles the ride metrics of
the paper's car (value, and the forward-mode Jacobian over 8 designs) with and without
``xla_cpu_use_fusion_emitters`` and prints compile and run times and the largest difference in
the results. ride_jax sets the option for jaxlib 0.9 in one place, ``ride_jax/_xla_cpu.py``;
this script names it as ``true`` in ``XLA_FLAGS`` so that the per-program option decides.
jaxlib 0.9 only (later jaxlibs have no such option).

    python experiments/xla_cpu_fusion_emitter.py [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

# Both variants are chosen per program below; the process-wide default is the emitter on.
_flags = os.environ.get("XLA_FLAGS", "")
os.environ["XLA_FLAGS"] = f"{_flags} --xla_cpu_use_fusion_emitters=true".strip()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)

from ride_jax import iso8608_road, paper_vehicle  # noqa: E402
from ride_jax._response import frequency as F  # noqa: E402


def _metrics(x):
    v = paper_vehicle().replace(
        k_susp=x[0] * jnp.ones(4), c_susp=x[1] * jnp.ones(4), k_seat=x[2], c_seat=x[3]
    )
    m = F._ride_metrics_jit.__wrapped__(v, iso8608_road("C"), 80 / 3.6, F.GRID, "sparse")
    return jnp.concatenate([jnp.stack([m.seat_aw, m.head_aw]), m.susp_defl_rms, m.tyre_load_ratio])


def _time(fun, arg, options):
    lowered = jax.jit(fun, compiler_options=options).lower(arg)
    start = time.perf_counter()  # XLA's compile only, not tracing and lowering
    compiled = lowered.compile()
    compile_s = time.perf_counter() - start
    out = jax.block_until_ready(compiled(arg))
    start = time.perf_counter()
    for _ in range(5):
        jax.block_until_ready(compiled(arg))
    return compile_s, (time.perf_counter() - start) / 5, np.asarray(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    x0 = jnp.array([20000.0, 1500.0, 30000.0, 500.0])
    xs = x0 * (1 + 0.1 * jax.random.uniform(jax.random.key(0), (8, 4)))
    cases = {"value": (_metrics, x0), "jacfwd x 8": (jax.vmap(jax.jacfwd(_metrics)), xs)}
    rows = {}
    for name, (fun, arg) in cases.items():
        on = _time(fun, arg, None)
        off = _time(fun, arg, {"xla_cpu_use_fusion_emitters": False})
        rows[name] = {
            "compile_s_emitters_on": on[0],
            "compile_s_emitters_off": off[0],
            "run_ms_emitters_on": 1e3 * on[1],
            "run_ms_emitters_off": 1e3 * off[1],
            "max_rel_difference": float(np.max(np.abs(on[2] - off[2]) / np.abs(on[2]))),
        }
    info = {"jax": jax.__version__, "python": platform.python_version(), "cases": rows}
    if args.json:
        print(json.dumps(info, indent=2))
        return
    for name, r in rows.items():
        print(
            f"{name:12s} compile {r['compile_s_emitters_on']:6.2f} s -> "
            f"{r['compile_s_emitters_off']:6.2f} s, run {r['run_ms_emitters_on']:7.2f} ms -> "
            f"{r['run_ms_emitters_off']:7.2f} ms, max rel difference {r['max_rel_difference']:.1e}"
        )


if __name__ == "__main__":
    main()
