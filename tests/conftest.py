"""Test configuration: float64 everywhere, as the command line uses; how the suite shares a machine.

The suite runs the runtime users run: jax's default CPU threading and async dispatch (its
code compiled with LLVM's optimisation off, below).

``python -m pytest`` runs the tests in pytest-xdist workers (``addopts`` in pyproject.toml):

- A test file runs whole in one worker, so its module fixtures and the programs its tests compile
  are built once, as in one process; a test marked ``xdist_group`` of its own (each notebook, run
  in its own kernel) may go to any worker. The slowest files are handed out first.
- Each worker keeps its compiled programs in its own persistent-cache folder,
  ``$RIDE_JAX_CACHE_DIR/pytest-<worker>``, or one under pytest's temporary folder when the
  variable is unset (the suite never writes to the user's cache). The folder is shared by the
  worker process (an in-process ``ride_jax._app.cli.main`` switches the cache on for the rest of the
  process) and the commands it starts. JAX writes an entry in place, not atomically: with one
  shared folder a process of one worker could read an entry the other is still writing.

The suite compiles with LLVM's optimisation off (``--xla_backend_optimization_level=0`` in
``XLA_FLAGS``, inherited by the commands, notebooks and processes the tests start). Most tests
compile a program and run it once or a few times on small inputs, so XLA:CPU's compile is most of
the suite: the option cut its CPU time by a third (BENCHMARKS.md, "the test suite compiles with
LLVM's optimisation off"). It changes how fast the machine code runs, not what it computes:
XLA's own optimisations (fusion, algebraic simplification, layout) are the same, and without
fast-math LLVM does not reorder floating-point arithmetic, so results agree with the default
build to round-off (``experiments/suite_opt_level.py``: 2e-16 to 4e-13). The command line, the
notebooks built for the site and the benchmarks compile with the default. An ``XLA_FLAGS`` that
already names the option is left as it is.
"""

from __future__ import annotations

import gc
import os
from pathlib import Path

import jax
import pytest

from ride_jax._app.xla_cpu import add_xla_flag, set_xla_cpu_flags

# Before jax's CPU backend starts (its first computation reads XLA_FLAGS); module docstring.
add_xla_flag("--xla_backend_optimization_level=0")
# The command line's jaxlib-0.9 option (ride_jax/_app/xla_cpu.py): the suite compiles as it does.
set_xla_cpu_flags()

jax.config.update("jax_enable_x64", True)
# jax's backend starts now, with one CPU device for every test of the worker: an in-process
# ``ride-jax sweep`` (ride_jax._app.cli.main) would otherwise split the CPU into one device per core
# for the rest of the worker, if it came first (ride_jax._design.batch.request_cpu_devices). The
# commands the tests start in their own interpreters do split it.
jax.devices()

_CACHE_VAR = "RIDE_JAX_CACHE_DIR"


@pytest.fixture(scope="session", autouse=True)
def _compilation_cache_per_worker(tmp_path_factory):
    """``$RIDE_JAX_CACHE_DIR/pytest-<worker>``, or a folder under pytest's (per-worker) basetemp."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    configured = os.environ.get(_CACHE_VAR)
    with pytest.MonkeyPatch.context() as patch:
        if configured is None:
            folder = tmp_path_factory.getbasetemp() / "jax-cache"
            patch.setenv(_CACHE_VAR, str(folder))
        elif configured:  # an empty value switches the cache off: it stays off
            patch.setenv(_CACHE_VAR, str(Path(configured).expanduser() / f"pytest-{worker}"))
        yield


@pytest.fixture
def watch_exported_calls(monkeypatch):
    """``watch()``: switch the compilation cache on (the worker's folder, above), which routes the
    library's programs through the command line's runner (``ride_jax._programs``), and record
    each ``exported_call`` of a fingerprinted program the runner makes as (its fingerprint's
    first item, whether every argument was concrete) in the list it returns. The runner is
    uninstalled afterwards."""
    import ride_jax as rj
    from ride_jax import _programs
    from ride_jax._app import cache
    from ride_jax._checks import is_concrete

    def watch() -> list[tuple[str, bool]]:
        calls = []
        real = cache.exported_call

        def spy(jitted, args, static, *, fingerprint, **options):
            if fingerprint is not None:  # a program the cache may keep; others are plain calls
                concrete = all(map(is_concrete, jax.tree.leaves(args)))
                calls.append((fingerprint[0], concrete))
            return real(jitted, args, static, fingerprint=fingerprint, **options)

        monkeypatch.setattr(cache, "exported_call", spy)
        rj.enable_compilation_cache()
        return calls

    previous = _programs.install_runner(None)
    _programs.install_runner(previous)
    yield watch
    _programs.install_runner(previous)


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_programs():
    """Drop every compiled program when a test file ends (``jax.clear_caches``; the next file's
    are on disk, in the persistent cache, if it needs them again).

    XLA:CPU maps each executable's machine code into memory and frees the mappings only with the
    executable: about 3 for a tiny program, about 780 for ``ride_metrics``' programs (jaxlib 0.9.2
    and 0.12.1 alike; ``experiments/jit_memory_mappings.py``). A worker that kept every program
    reached 60 300 of Linux's ``vm.max_map_count`` (65 530 by default) on jaxlib 0.12.1, and one
    that passed it failed every later compile with "Failed to materialize symbols"; with this
    fixture the most was 13 500."""
    yield
    jax.clear_caches()
    gc.collect()


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config: pytest.Config) -> int | None:
    """``-n auto``: one worker per core, at most 4 (the longest file bounds the run beyond that,
    and each worker holds a jax runtime of its own); PYTEST_XDIST_AUTO_NUM_WORKERS overrides."""
    if "PYTEST_XDIST_AUTO_NUM_WORKERS" in os.environ:
        return None  # pytest-xdist's own reading of it
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(4, cores or 1))


# The files that take longest, longest first: handed out first (``--no-loadscope-reorder`` keeps
# this order), so that no long file starts when the other workers are nearly done. Only the order
# of the files changes, never the order of the tests in a file.
SLOW_FIRST = (
    "tests/test_readme.py",
    "tests/test_notebooks.py",
    "tests/test_optimise.py",
    "tests/test_mujoco.py",
    "tests/test_distributed.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # --dist loadgroup hands out a test without an xdist_group mark on its own: its file's group.
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    rank = {path: i for i, path in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))
