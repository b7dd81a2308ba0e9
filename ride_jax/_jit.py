"""``jit``: :func:`jax.jit` with the compile options ride_jax's programs are built with.

Every compiled program of ride_jax goes through this one function, so that an option that
jaxlib needs for these programs lives in one place.

**XLA:CPU's fusion emitter on jaxlib 0.9** (openxla/xla#41173; downstream jax-ml/jax#35646 and
#35958). From jaxlib 0.9.1 the CPU backend emits fusions through its new tiled fusion emitter,
whose symbolic tile analysis is slow for the many small fusions of ride_jax's unrolled complex
solve. Switching it off (``xla_cpu_use_fusion_emitters=False``) cuts XLA's compile of the ride
metrics under ``jacfwd`` x ``vmap`` (8 designs) from 18.3 s to 9.7 s and their run time from 32
to 22 ms, and the backend compile of a whole ``ride-jax optimise`` from 33 s to 21 s (2-core VM;
``experiments/xla_cpu_fusion_emitter.py`` reproduces it; results agree to 7e-13). jaxlib 0.11.1+
has no such option (it refuses unknown options), so it is set only for jaxlib 0.9, the version
this project pins Python 3.11 to. The option changes code generation only.
"""

from __future__ import annotations

import functools
import importlib.metadata

import jax

__all__ = ["COMPILER_OPTIONS", "jit"]


def _compiler_options() -> dict[str, bool]:
    try:
        major, minor = (int(p) for p in importlib.metadata.version("jaxlib").split(".")[:2])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return {}
    return {"xla_cpu_use_fusion_emitters": False} if (major, minor) < (0, 10) else {}


COMPILER_OPTIONS: dict[str, bool] = _compiler_options()


def jit(fun=None, /, **kwargs):
    """:func:`jax.jit` with :data:`COMPILER_OPTIONS`; usable as ``@jit``, ``@partial(jit, ...)``."""
    if fun is None:
        return functools.partial(jit, **kwargs)
    return jax.jit(fun, compiler_options=COMPILER_OPTIONS or None, **kwargs)
