"""JAX's persistent compilation cache in the user's cache folder, and traced programs beside it.

A ``ride-jax`` command compiles the same few programs every time it runs; with this cache a
repeated command loads them from disk instead. JAX keys every entry by the program, the jax and
jaxlib versions, the backend and the compile options, so one folder is safe to share between
versions, and deleting it only costs the next run its compile time.

The compilation cache skips XLA's compile, not the tracing and lowering before it. For the
optimiser's program (the model under ``vmap(jacfwd)`` inside a ``while_loop``) those take 8 of
a warm ``ride-jax optimise``'s 20 s, and 5 of a warm ``comfort``'s 8 s, so :func:`exported_call`
also keeps the commands' programs traced (the optimiser's solve, the stationary comfort
program, the seat-PSD figure's curves, ``simulate``'s and the sweep's), as :mod:`jax.export`
serialisations in the ``exported`` subfolder: a repeated run deserialises one (a fraction of a
second) and JAX's cache then supplies the compiled code. Every edit or upgrade of ride_jax, jax
or jaxlib gives its programs new keys, so a program not used for :data:`MAX_AGE_DAYS` is deleted
when a new one is written (using one, by loading it, renews it).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .xla_cpu import jaxlib_version

__all__ = [
    "compilation_cache_dir",
    "enable_compilation_cache",
    "quiet_cache_load_log",
    "exported_call",
    "install",
]

ENV_VAR = "RIDE_JAX_CACHE_DIR"


def _platform_cache_home() -> Path:
    if sys.platform == "win32":
        local = os.environ.get("LOCALAPPDATA")
        return Path(local) if local else Path.home() / "AppData" / "Local"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    xdg = os.environ.get("XDG_CACHE_HOME")
    # The XDG spec ignores a relative path.
    return Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"


def quiet_cache_load_log() -> None:
    """Before jax is imported: silence jaxlib < 0.12's false error line on every cache hit.

    jaxlib 0.9-0.11's XLA:CPU loader logs three ERROR/WARNING lines for every executable it
    loads from the cache ("Target machine feature +prefer-no-gather is not supported on the
    host machine"), though the entry was compiled on this very machine and loads fine: it
    counts LLVM tuning preferences as CPU features (jax-ml/jax#38445, openxla/xla#44565; gone in
    jaxlib 0.12). A warm ``ride-jax modes`` would print ~400 such lines. Only C++ log lines are
    hidden (``TF_CPP_MIN_LOG_LEVEL=3``), only for those jaxlib versions; errors reach the command
    line as Python exceptions regardless. ``RIDE_JAX_XLA_LOGS=1`` keeps the level as it is.

    An inherited ``TF_CPP_MIN_LOG_LEVEL=1`` is not taken as the user's choice: ``import jax``
    sets exactly that (``os.environ.setdefault``), so every ``ride-jax`` started from a Python
    process that has imported jax (a notebook, a test) inherits it and printed the lines again.
    """
    if os.environ.get("RIDE_JAX_XLA_LOGS") == "1" or "jax" in sys.modules:
        return
    if os.environ.get("TF_CPP_MIN_LOG_LEVEL", "1") not in ("0", "1"):
        return  # already quieter (2: errors only, 3: nothing)
    version = jaxlib_version()
    if version is not None and version < (0, 12):
        os.environ["TF_CPP_MIN_LOG_LEVEL"] = "3"


def compilation_cache_dir() -> Path | None:
    """The folder ride_jax's command line keeps compiled programs in, or None when switched off.

    ``$RIDE_JAX_CACHE_DIR`` when it is set (an empty value switches the cache off), otherwise
    ``ride_jax/jax`` under the platform's user cache folder: ``$XDG_CACHE_HOME`` or ``~/.cache``
    on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows.

    Returns:
        The folder (not necessarily existing yet), or None.
    """
    if ENV_VAR in os.environ:
        value = os.environ[ENV_VAR]
        return Path(value).expanduser() if value else None
    return _platform_cache_home() / "ride_jax" / "jax"


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Switch on JAX's persistent compilation cache, so a repeated program compiles nothing.

    The ``ride-jax`` command line calls this; a script or notebook may call it too, before its
    first compilation (JAX opens the cache once per process). It changes JAX's global
    configuration: ``jax_compilation_cache_dir``, and caches every program however small or fast
    to compile (ride_jax's programs compile in 0.1-20 s). With the cache on, a concrete call of
    :func:`ride_jax.optimise` (a frequency-domain problem), :func:`ride_jax.simulate` (a linear
    vehicle), :func:`ride_jax.evaluate` or :func:`ride_jax.sensitivities`, and the ``comfort``
    command's program, also keeps its traced program in the folder's ``exported`` subfolder
    (:func:`exported_call`), where a program unused for ``MAX_AGE_DAYS`` (30) is deleted. JAX's
    compiled programs are not size-bounded (JAX's eviction needs the ``filelock`` package: set
    ``jax_compilation_cache_max_size`` yourself if you have it); a command adds a few MB, and
    the folder can be deleted at any time. With jaxlib older than 0.12 every cache hit logs a
    false "Target machine feature ... is not supported" error (see
    :func:`quiet_cache_load_log`); set ``TF_CPP_MIN_LOG_LEVEL=3`` before importing jax to hide
    it.

    Args:
        path: cache folder; default :func:`compilation_cache_dir` (``$RIDE_JAX_CACHE_DIR`` or the
            user cache folder). If a cache folder is already configured in JAX (e.g. through
            ``JAX_COMPILATION_CACHE_DIR``) and neither ``path`` nor ``$RIDE_JAX_CACHE_DIR`` is
            given, that folder is kept.

    Returns:
        The folder in use, or None when the cache is off (``RIDE_JAX_CACHE_DIR`` empty) or the
        folder cannot be created (then everything still works, compiled afresh each run).
    """
    import jax

    if path is None:
        configured = jax.config.jax_compilation_cache_dir
        if configured and ENV_VAR not in os.environ:
            folder = Path(configured)
        else:
            folder = compilation_cache_dir()
            if folder is None:
                return None
    else:
        folder = Path(path).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # a read-only home must not stop the command; it just compiles each time
    if not os.access(folder, os.W_OK):
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    # JAX's defaults skip programs that compile in under 1 s; most of ours are such, and together
    # they are most of a command's start-up. -1: no minimum entry size, and no override by JAX.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    install()
    return folder


# --- traced programs (jax.export) --------------------------------------------------------------


# XLA's options for a program that evaluates one design once (``ride-jax comfort``'s report, a
# figure's curves), whose cost is its compile: LLVM's optimisation of the emitted code off, as
# the test suite compiles (tests/conftest.py). XLA's own passes are unchanged and, without
# fast-math, LLVM reorders no floating-point arithmetic: the comfort program's values moved by
# 5e-15 (the seat-PSD figure's curves by 1e-12 at single frequencies: its exp and pow are
# emitted differently), its compile fell from 2.8-3.6 to 1.7-1.9 s (jaxlib 0.12.1) and from 1.8
# to 1.1 s (0.9.2), and its run grew from 2 to 4 ms (BENCHMARKS.md, 2026-12-18, eleventh
# session).
ONE_DESIGN_OPTIONS = {"xla_backend_optimization_level": 0}

# The library's classes that appear in the output of a program the cache exports: a deserialised
# program's output needs them registered (:func:`_register_outputs`), once per process.
EXPORTED_OUTPUTS = (
    ("ride_jax._response.frequency", "RideMetrics"),
    ("ride_jax._response.whole_body", "WholeBodyMetrics"),
)


@functools.cache
def _register_outputs() -> None:
    """Register :data:`EXPORTED_OUTPUTS` (``register_dataclass`` classes without static fields)
    for :mod:`jax.export`'s serialisation."""
    import jax

    for module, name in EXPORTED_OUTPUTS:
        cls = getattr(importlib.import_module(module), name)
        jax.export.register_pytree_node_serialization(
            cls,
            serialized_name=f"ride_jax.{name}",
            serialize_auxdata=lambda aux: b"",
            deserialize_auxdata=lambda data: (),
        )


def install() -> None:
    """Make the library's programs run through :func:`exported_call` (``ride_jax._programs``):
    traced once per machine with the cache on, one-design programs compiled with
    :data:`ONE_DESIGN_OPTIONS`."""
    from .._programs import install_runner

    install_runner(_runner)


def _runner(jitted, args, static, *, fingerprint, one_design):
    options = ONE_DESIGN_OPTIONS if one_design else None
    return exported_call(jitted, args, static, fingerprint=fingerprint, compiler_options=options)


@functools.cache
def _source_digest() -> str:
    """sha256 of ride_jax's own source: a traced program is only as valid as the code it came
    from (an edited or upgraded ride_jax must not load a program traced from the old one)."""
    digest = hashlib.sha256()
    package = Path(__file__).parent.parent
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _aval(leaf: Any) -> list:
    import jax.numpy as jnp

    weak = isinstance(leaf, (bool, int, float, complex))
    return [list(jnp.shape(leaf)), str(jnp.result_type(leaf)), weak]


# A file in ``exported`` not used (written or loaded) for this many days is deleted when a new
# program is written there: the folder holds what is in use, not every version ever traced.
MAX_AGE_DAYS = 30

# Programs already exported or loaded in this process, by key: a repeated call dispatches at once.
_EXPORTED: dict[str, Callable] = {}


def exported_call(
    jitted: Callable,
    args: tuple,
    static: dict[str, Any],
    *,
    fingerprint: Any,
    compiler_options: dict[str, Any] | None = None,
) -> Any:
    """``jitted(*args, **static)``, traced once per machine instead of once per process.

    With the compilation cache on (:func:`enable_compilation_cache`) and a ``fingerprint``, the
    program is exported (:func:`jax.export.export`) on its first run and written to
    ``<cache>/exported/<key>.jax``; a later run with the same key deserialises it instead of
    tracing and lowering ``jitted`` again, and JAX's compilation cache supplies the compiled code
    (the first run, too, calls the exported program, so both compile one and the same module).
    Without the cache or a fingerprint, or under a transformation (a tracer among the
    arguments: ``jit``, ``vmap``, ``grad``), this is a plain call.

    Arguments:
        jitted: a ``jax.jit`` function.
        args: its positional arguments (arrays, Python scalars, PyTrees of them).
        static: its static keyword arguments.
        fingerprint: JSON-serialisable data that determines everything ``jitted`` bakes into
            the program from ``static`` (None: not exportable, a plain call). The key is its
            sha256 together with the arguments' shapes and dtypes, the jax and jaxlib versions,
            ``jax_enable_x64``, the backend and ride_jax's own source, so a program is never
            loaded for anything but what it was traced for. The arguments' tree structure is
            in the key as text, with the static fields of their classes: those must be plain
            values (names, numbers), never arrays, whose text numpy abbreviates. A file that
            cannot be read back (a half-written, corrupted or older-format one) is traced and
            written again. Writing a file deletes those not used for :data:`MAX_AGE_DAYS`.
        compiler_options: XLA options (``jax.jit``'s) for the program of concrete arguments,
            with or without the cache (e.g. :data:`ONE_DESIGN_OPTIONS`); under a
            transformation the enclosing program's options hold.

    Returns:
        The output of ``jitted``.
    """
    import jax
    import jaxlib
    from jax._src import core as jax_core

    from .._checks import is_concrete

    cache = jax.config.jax_compilation_cache_dir
    # The program takes the arguments' leaves, so their classes (a Vehicle, a road) need no
    # serialisation of their own: the tree structure is part of the key instead.
    leaves, tree = jax.tree.flatten(args)
    # Concrete arguments inside someone else's trace (a jax.eval_shape or jit that closes over a
    # concrete design) are a nested call: no options of its own (jax refuses compiler_options on
    # a nested jit), nothing exported. jax has no public "at top level" query; trace_state_clean
    # is what jit itself asks (jax 0.9.2 and 0.12.1 alike).
    concrete = all(map(is_concrete, leaves)) and jax_core.trace_state_clean()
    if fingerprint is None or not cache or not concrete:
        if concrete and compiler_options:
            options = tuple(sorted(compiler_options.items()))
            return _with_options(jitted, tuple(static), options)(*args, **static)
        return jitted(*args, **static)
    record = {
        "fingerprint": fingerprint,
        "compiler_options": compiler_options,
        "args": str(tree),
        "avals": [_aval(a) for a in leaves],
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "x64": bool(jax.config.jax_enable_x64),
        "backend": jax.default_backend(),
        "ride_jax": _source_digest(),
    }
    key = hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:40]
    call = _EXPORTED.get(key)
    if call is None:
        path = Path(cache) / "exported" / f"{key}.jax"
        _register_outputs()  # deserialising needs the output's classes registered

        exported = None
        # Whatever a missing, damaged or foreign file raises (OSError, struct.error, ...), the
        # program is traced again.
        with contextlib.suppress(Exception):
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
            _load_lapack_kernels()
            os.utime(path)  # used: renewed against _prune_unused
        if exported is None:
            flat = jax.jit(lambda *x: jitted(*jax.tree.unflatten(tree, x), **static))
            exported = jax.export.export(flat)(*leaves)
            _write_quietly(path, exported.serialize)
            _prune_unused(path.parent)
        call = _EXPORTED[key] = jax.jit(exported.call, compiler_options=compiler_options)
    return call(*leaves)


@functools.cache
def _with_options(jitted: Callable, static: tuple[str, ...], options: tuple) -> Callable:
    """``jitted`` compiled with XLA ``options`` (one wrapper per combination: its own jit cache)."""
    import jax

    return jax.jit(jitted, static_argnames=static, compiler_options=dict(options))


@functools.cache
def _load_lapack_kernels() -> None:
    """Make jaxlib load its LAPACK kernels, as lowering any LAPACK call does.

    jaxlib < 0.12 loads them only when jax lowers a LAPACK call: a deserialised program that
    calls ``eigh`` in a process that has lowered none runs a null kernel pointer (SIGSEGV;
    jax-ml/jax#29610, reproducer ``experiments/export_lapack_segfault.py``; jaxlib 0.12.1 is
    fine). Lowering one small ``eigh`` (no compile) loads them all. Remove once ride_jax needs
    jax >= 0.12.
    """
    import jax
    import jax.numpy as jnp

    jax.jit(jnp.linalg.eigh).lower(jax.ShapeDtypeStruct((2, 2), jnp.float32))


def _prune_unused(folder: Path) -> None:
    """Delete the files in ``folder`` not modified (written or loaded) for :data:`MAX_AGE_DAYS`;
    one that cannot be deleted (another process's, a read-only folder) is left."""
    oldest = time.time() - MAX_AGE_DAYS * 86400
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            with contextlib.suppress(OSError):
                if entry.is_file() and entry.stat().st_mtime < oldest:
                    os.unlink(entry.path)


def _write_quietly(path: Path, data: Callable[[], bytes]) -> None:
    """Write a cache file atomically, at once even inside a command's output transaction; a
    cache that cannot be written (a read-only folder, an output class not in
    :data:`EXPORTED_OUTPUTS`)
    is skipped, never an error."""
    from .._io import write_bytes_atomic

    with contextlib.suppress(OSError, ValueError):
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, data(), now=True)
