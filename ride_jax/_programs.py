"""The door between the library's compiled programs and the application's speed machinery.

The library's top-level programs (a concrete design's comfort program, the PSD figure's curves,
the optimiser's solve, ``simulate``'s program, a sweep's chunks) are called through :func:`call`.
By default that is the plain call of the jitted function: the library keeps nothing on disk and
sets no compiler option. An application installs a runner with :func:`install_runner`: the
``ride-jax`` command line (and :func:`ride_jax.enable_compilation_cache`, its opt-in for Python
users) installs one that keeps traced programs on disk and compiles one-design programs with
LLVM's optimisation off (``ride_jax._app.cache``). The physics says what a program is
(``fingerprint``, ``one_design``); the application decides what to do with it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol


class Runner(Protocol):
    def __call__(
        self,
        jitted: Callable,
        args: tuple,
        static: dict[str, Any],
        *,
        fingerprint: Any,
        one_design: bool,
    ) -> Any: ...


_RUNNER: list[Runner | None] = [None]


def call(
    jitted: Callable,
    args: tuple,
    static: dict[str, Any] | None = None,
    *,
    fingerprint: Any = None,
    one_design: bool = False,
) -> Any:
    """``jitted(*args, **static)``, through the installed runner if there is one.

    Arguments:
        jitted: a ``jax.jit`` function.
        args: its positional arguments (arrays, scalars, PyTrees of them).
        static: its static keyword arguments.
        fingerprint: JSON-serialisable data that determines everything ``jitted`` bakes into the
            program from ``static``, or None: a runner may key a stored program by it.
        one_design: the program evaluates one design, so compiling it is most of its cost.
    """
    static = static or {}
    runner = _RUNNER[0]
    if runner is None:
        return jitted(*args, **static)
    return runner(jitted, args, static, fingerprint=fingerprint, one_design=one_design)


def install_runner(runner: Runner | None) -> Runner | None:
    """Install ``runner`` for every later :func:`call` (None: plain calls); returns the previous."""
    previous, _RUNNER[0] = _RUNNER[0], runner
    return previous
