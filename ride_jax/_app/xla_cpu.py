"""An XLA:CPU option for jaxlib 0.9: the command line's choice, and an opt-in for Python users.

**The tiled fusion emitter** (openxla/xla#41173; downstream jax-ml/jax#35646 and #35958). From
jaxlib 0.9.1 XLA:CPU emits fusions through its tiled fusion emitter, whose symbolic tile
analysis is slow to compile. ride_jax's stationary response (an unrolled sparse complex LDL
solve, many small fusions) is hit hardest under ``jacfwd`` x ``vmap`` (the batch sensitivities;
the optimiser's L-BFGS program before it took the dense solve,
``ride_jax._design.optimise.SOLVER``).
``--xla_cpu_use_fusion_emitters=false`` (the code generation of jaxlib 0.9.0) cuts XLA's compile
of the (sparse) ride metrics' Jacobian over 8 designs from 13.0 s to 7.6 s (their value: 4.1 s
to 2.5 s) on the Intel Xeon VM, and from 4.6 s to 2.9 s (value 2.4 s to 1.9 s) on the AMD EPYC VM
(2026-12-18), and the whole test suite's CPU time by 28 %; run times move by up to 30 % either way
from run to run, results agree to 7e-13 (quiet 2-core VM; ``experiments/xla_cpu_fusion_emitter.py``
reproduces it, BENCHMARKS.md has the figures). Of the programs measured, one compiles slower
with it: the reverse-mode gradient of a batched ``stationary_rms`` (``benchmark_frequency.py``:
39.5 s against 22.7 s); the optimiser, the command line and the suite use forward mode or none.

XLA reads ``XLA_FLAGS`` once, when jax's backend starts (its first computation), so the option
is added to the environment before that: by the ``ride-jax`` command line before it imports
jax, by the test suite's conftest, and by a Python user who calls
:func:`ride_jax.set_xla_cpu_flags` before computing anything (``import ride_jax`` changes no
setting). It then holds for the whole process. It is added only for jaxlib 0.9 (the version
Python 3.11 resolves to): jaxlib 0.11.1+ has no such flag and would stop at an unknown one.
An ``XLA_FLAGS`` that already names the option is the user's choice and is left as it is.
Processes started afterwards inherit the variable: harmless with the same jaxlib, but a Python
of another environment with jaxlib 0.11.1+ would stop at the unknown flag (clear ``XLA_FLAGS``
for such a child).
"""

from __future__ import annotations

import importlib.metadata
import os

FLAG = "--xla_cpu_use_fusion_emitters=false"


def jaxlib_version() -> tuple[int, int] | None:
    """jaxlib's (major, minor) from its installed metadata (jax not imported), or None."""
    try:
        major, minor = (int(p) for p in importlib.metadata.version("jaxlib").split(".")[:2])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return None
    return major, minor


def names_option(option: str) -> bool:
    """Whether ``XLA_FLAGS`` already names the XLA ``option`` (``xla_...``, no dashes)."""
    return option in os.environ.get("XLA_FLAGS", "")


def add_xla_flag(flag: str) -> None:
    """Append ``flag`` (``--name=value``) to ``XLA_FLAGS`` unless the variable already names the
    option: a value the user (or a parent process) chose is left as it is. Effective only before
    jax's backend starts."""
    if not names_option(flag.split("=")[0].lstrip("-")):
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {flag}".strip()


def set_xla_cpu_flags() -> None:
    """Add the command line's XLA:CPU option to ``XLA_FLAGS`` (jaxlib 0.9 only), for this process.

    ``--xla_cpu_use_fusion_emitters=false`` compiles the frequency kernel's programs faster on
    jaxlib 0.9 (openxla/xla#41173; module docstring). Effective only when called before jax
    computes anything; an ``XLA_FLAGS`` that already names the option is left as it is, and other
    jaxlibs (which have no such flag) get nothing.
    """
    if jaxlib_version() == (0, 9):
        add_xla_flag(FLAG)
