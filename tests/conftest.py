"""Test configuration: float64 everywhere, as the command line uses.

jaxlib 0.10's CPU runtime can hang (every thread idle) when batched LAPACK kernels or async
dispatch meet its intra-op thread pool under load (seen during development; cf.
jax-ml/jax#25861). The suite runs with single-threaded Eigen and synchronous CPU dispatch, the
documented workarounds, so a CI run cannot wedge; the library itself changes no flags.
"""

import os

_FLAG = "--xla_cpu_multi_thread_eigen=false"
if _FLAG not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _FLAG).strip()

import jax  # noqa: E402  (after XLA_FLAGS)

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_cpu_enable_async_dispatch", False)
