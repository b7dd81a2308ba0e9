"""JAX's persistent compilation cache in the user's cache folder.

A ``ride-jax`` command compiles the same few programs every time it runs; with this cache a
repeated command loads them from disk instead. JAX keys every entry by the program, the jax and
jaxlib versions, the backend and the compile options, so one folder is safe to share between
versions, and deleting it only costs the next run its compile time.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ._xla_cpu import jaxlib_version

__all__ = ["compilation_cache_dir", "enable_compilation_cache", "quiet_cache_load_log"]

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
    to compile (ride_jax's programs compile in 0.1-20 s). The folder is not size-bounded (JAX's
    eviction needs the ``filelock`` package: set ``jax_compilation_cache_max_size`` yourself if you
    have it); a command adds a few MB, and the folder can be deleted at any time. With jaxlib
    older than 0.12 every cache hit logs a false "Target machine feature ... is not supported"
    error (see :func:`quiet_cache_load_log`); set ``TF_CPP_MIN_LOG_LEVEL=3`` before importing jax
    to hide it.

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
    return folder
