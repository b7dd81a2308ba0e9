"""Reproducer: a deserialised jax.export program that calls LAPACK crashes a fresh process.

jax-ml/jax#29610 (partly fixed by jax-ml/jax#33522): jaxlib loads its LAPACK kernels (the
function pointers behind ``eigh``'s custom call) when jax *lowers* a LAPACK call, not when an
executable runs one. A process that deserialises an exported program and calls it without having
lowered any LAPACK call itself runs the kernel through a null pointer: SIGSEGV. Seen on jaxlib
0.9.2; jaxlib 0.12.1 runs it. ride_jax's optimiser keeps its traced program on disk
(``ride_jax/_cache.py``, ``exported_call``) and, in that one place, lowers one small ``eigh``
before the first deserialised call.

This script exports ``eigh`` of a 3 x 3 matrix, writes it to a temporary file, and starts two
fresh processes that deserialise and call it: one as is, one after the workaround. It prints each
child's exit status (-11: SIGSEGV) and output.

    python experiments/export_lapack_segfault.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import jax
import jax.numpy as jnp

CHILD = """
import sys
import jax
import jax.numpy as jnp

if sys.argv[2] == "workaround":
    jax.jit(jnp.linalg.eigh).lower(jax.ShapeDtypeStruct((2, 2), jnp.float32))
exported = jax.export.deserialize(bytearray(open(sys.argv[1], "rb").read()))
print(exported.call(jnp.diag(jnp.arange(3.0)))[0])
"""


def main() -> None:
    print(f"jax {jax.__version__}, jaxlib {jax.lib.__version__}")
    exported = jax.export.export(jax.jit(lambda a: tuple(jnp.linalg.eigh(a))))(jnp.eye(3))
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "eigh.jax")
        with open(path, "wb") as fh:
            fh.write(exported.serialize())
        for variant in ("as is", "workaround"):
            run = subprocess.run(
                [sys.executable, "-c", CHILD, path, variant], capture_output=True, text=True
            )
            print(f"{variant:>10}: exit status {run.returncode}, output {run.stdout.strip()!r}")


if __name__ == "__main__":
    main()
