"""The test suite's compiler setting gives the default build's numbers (tests/conftest.py).

The suite compiles with ``--xla_backend_optimization_level=0`` (LLVM's optimisation off) because
it is compile-bound. This script runs the same computations in two fresh processes, one with the
option and one without, and prints the largest relative difference of each: seat a_w and head
a_w of six random designs (the stationary response), the gradient of seat a_w with respect to
the seat damper (reverse mode) and the r.m.s. seat acceleration of a 4 s simulation on a random
class C road (4 000 steps). Round-off only is expected (1e-16 to 1e-12).

    python experiments/suite_opt_level.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

_CHILD = """
import json
import jax
import numpy as np
jax.config.update("jax_enable_x64", True)
import ride_jax as rj
rng = np.random.default_rng(1)
base, road = rj.paper_vehicle(), rj.iso8608_road("C")
designs = [
    base.replace(
        k_susp=np.asarray(base.k_susp) * rng.uniform(0.5, 2, 4),
        c_susp=np.asarray(base.c_susp) * rng.uniform(0.5, 2, 4),
        c_seat=float(base.c_seat) * rng.uniform(0.5, 2),
    )
    for _ in range(6)
]
metrics = [rj.ride_metrics(v, road, speed=22.0) for v in designs]
seat = lambda c: rj.ride_metrics(base.replace(c_seat=c), road, speed=22.0).seat_aw
grad = jax.jit(jax.grad(seat))
run = rj.simulate(base, road, speed=22.0, duration=4.0, dt=1e-3, key=jax.random.key(0))
print(json.dumps({
    "seat a_w": [float(m.seat_aw) for m in metrics],
    "head a_w": [float(m.head_aw) for m in metrics],
    "d seat a_w / d c_seat": [float(grad(float(v.c_seat))) for v in designs],
    "simulated seat r.m.s.": [float(np.sqrt(np.mean(np.asarray(run["seat_acc"]) ** 2)))],
}))
"""


def _run(flags: str) -> dict[str, list[float]]:
    env = dict(os.environ, XLA_FLAGS=flags, RIDE_JAX_CACHE_DIR="")
    out = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    default, suite = _run(""), _run("--xla_backend_optimization_level=0")
    for name, values in default.items():
        a, b = np.asarray(values), np.asarray(suite[name])
        print(f"{name:<24} largest relative difference {np.max(np.abs(a - b) / np.abs(a)):.1e}")


if __name__ == "__main__":
    main()
