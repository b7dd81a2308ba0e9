"""Reproducer: every program XLA:CPU compiles holds memory mappings until it is freed.

A long-lived process that compiles many programs (a test-suite worker) runs into Linux's
``vm.max_map_count`` (``/proc/sys/vm/max_map_count``, 65 530 by default): from then on each new
compile fails with "INTERNAL: Failed to materialize symbols: { (<xla_jit_dylib_N>, { ... }) }"
(seen in a jaxlib 0.12.1 test worker; in the next run, which passed, a worker reached 60 300
mappings). This script compiles ``--programs`` small distinct programs, then one of
ride_jax's (the frequency response's metrics), and prints the process's mapping count after each
step and after ``jax.clear_caches()``, which frees them: the test suite clears the caches when
each test file ends (``tests/conftest.py``)::

    python experiments/jit_memory_mappings.py [--programs 150]
"""

from __future__ import annotations

import argparse
import gc

import jax
import jax.numpy as jnp


def mappings() -> int:
    with open("/proc/self/maps") as fh:
        return sum(1 for _ in fh)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--programs", type=int, default=150)
    args = parser.parse_args()
    jax.config.update("jax_enable_x64", True)
    with open("/proc/sys/vm/max_map_count") as fh:
        limit = int(fh.read())
    print(f"jax {jax.__version__}; vm.max_map_count {limit}; at start {mappings()} mappings")
    start = mappings()
    for i in range(args.programs):
        f = jax.jit(lambda x, i=i: jnp.sin(x) * i + jnp.cos(x * i))
        f(jnp.ones(10 + i)).block_until_ready()
    small = mappings()
    each = (small - start) / args.programs
    print(f"after {args.programs} small programs: {small} ({each:.1f} each)")

    import ride_jax as rj

    before = mappings()
    rj.ride_metrics(rj.paper_vehicle(), rj.iso8608_road("C"), speed=20.0)
    print(f"after ride_metrics' program: {mappings()} (+{mappings() - before})")
    jax.clear_caches()
    gc.collect()
    print(f"after jax.clear_caches(): {mappings()}")


if __name__ == "__main__":
    main()
