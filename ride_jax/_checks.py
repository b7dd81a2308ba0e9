"""Argument validation shared by every module: one home for "finite and > 0".

Two kinds of check live here:

- **Boundary checks** (``check_*``) on concrete user input (constructor values, function
  arguments, file contents). They raise ``ValueError`` naming the argument, its value and the
  valid range, e.g. ``"k_susp must be > 0 N/m and finite, got -5.0"``. On a tracer (inside
  ``jax.jit``/``vmap``/``grad``) they do nothing: a traced value cannot be inspected, and an
  invalid traced design is turned into NaN by :func:`ride_jax.assemble` instead (docs/model.md,
  "Invalid designs").
- **Traceable predicates** (:func:`holds`) that return a boolean array, used to build that NaN
  mask inside compiled code.

Rules are named by short strings: ``"pos"`` (> 0), ``"nonneg"`` (>= 0), ``"real"`` (finite),
each written once (:data:`RULE_TEST`) and applied to numpy values at the boundary and to jnp
values inside compiled code.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "RULE_TEST",
    "RULE_TEXT",
    "as_jax_arrays",
    "check_finite",
    "check_nonnegative",
    "check_positive",
    "check_history_bytes",
    "MAX_HISTORY_BYTES",
    "memory_bytes",
    "check_rule",
    "check_scalar",
    "float_array",
    "holds",
    "number_array",
    "is_concrete",
]

RULE_TEXT: dict[str, str] = {"pos": "> 0", "nonneg": ">= 0", "real": "finite"}
# What each rule asks of a finite value; the operators work on numpy and jnp arrays alike.
RULE_TEST: dict[str, Any] = {
    "pos": lambda a: a > 0,
    "nonneg": lambda a: a >= 0,
    "real": lambda a: True,
}


def is_concrete(x: Any) -> bool:
    """False for tracers and for the placeholders JAX puts in trees while transforming them
    (``object()`` leaves; ``jax.stages.ArgInfo`` and abstract values while ``jax.export``
    lowers a program)."""
    return (
        not isinstance(x, jax.core.Tracer | jax.core.AbstractValue | jax.stages.ArgInfo)
        and x is not None
        and type(x) is not object
    )


def as_jax_arrays(tree: Any) -> Any:
    """``tree`` with every leaf a jax array: concrete input, checked in numpy, handed over.

    A device transfer only (``jax.device_put``, the same dtype as ``jnp.asarray``): an eager
    ``jnp.asarray`` compiles a program, of a Python scalar a ``convert_element_type`` and, on
    jax 0.12, of any numpy array a ``stage`` for each new shape (14 of them in a ``ride-jax
    comfort``: 0.27 s with an empty cache and 0.09-0.11 s with a warm one, against 0.02 s for
    the transfers; BENCHMARKS.md, 2026-12-18, twelfth session).
    """
    return jax.tree.map(lambda a: jax.device_put(np.asarray(a)), tree)


def float_array(value: Any) -> np.ndarray | jax.Array:
    """``value`` as an array of JAX's default float dtype: a numpy array for a concrete value
    (checked and shaped in numpy, then handed over by :func:`as_jax_arrays`: an eager
    ``jnp.asarray`` compiles a program), ``jnp.asarray`` for a traced one. Raises numpy's
    TypeError or ValueError for what is not a number."""
    dtype = jnp.result_type(float)
    if isinstance(value, jax.core.Tracer):
        return jnp.asarray(value, dtype=dtype)
    return np.asarray(value, dtype=dtype)


def _message(name: str, rule: str, unit: str, shown: Any) -> str:
    unit = f" {unit}" if unit else ""
    if rule == "real":
        return f"{name} must be finite{unit}, got {shown!r}"
    return f"{name} must be {RULE_TEXT[rule]}{unit} and finite, got {shown!r}"


def _ok(arr, rule: str, isfinite):
    """Elementwise ``rule`` of ``arr`` (numpy or jnp, with that module's ``isfinite``)."""
    if rule not in RULE_TEST:
        raise ValueError(f"unknown rule {rule!r}; valid: {', '.join(RULE_TEXT)}")
    return isfinite(arr) & RULE_TEST[rule](arr)


def number_array(name: str, value: Any, unit: str = "") -> np.ndarray:
    """A concrete value as a float numpy array; ValueError naming ``name`` for a non-number.

    Raises:
        ValueError: ``"travel must be a number of m, got 'x'"`` (``unit`` may be empty).
    """
    what = f"{name} must be a number" + (f" of {unit}" if unit else "")
    if isinstance(value, str | bytes):
        raise ValueError(f"{what}, got {value!r}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}, got {value!r}") from None


def check_rule(name: str, value: Any, rule: str, unit: str = "") -> None:
    """Raise ``ValueError`` if a concrete value (scalar or array) breaks ``rule``.

    Arguments:
        name: the argument's name as the user spells it.
        value: number or array; a tracer is not checked.
        rule: ``"pos"`` (> 0), ``"nonneg"`` (>= 0) or ``"real"`` (finite).
        unit: unit shown in the message (``"N/m"``), may be empty.

    Raises:
        ValueError: naming ``name``, the first offending value and the valid range; also for a
            value that is not a number.
    """
    if not is_concrete(value):
        return
    arr = number_array(name, value)
    ok = _ok(arr, rule, np.isfinite)
    if not np.all(ok):
        raise ValueError(_message(name, rule, unit, float(arr[~ok].ravel()[0])))


def check_positive(name: str, value: Any, unit: str = "") -> None:
    """:func:`check_rule` with ``"pos"``: finite and > 0 (arrays checked elementwise)."""
    check_rule(name, value, "pos", unit)


def check_nonnegative(name: str, value: Any, unit: str = "") -> None:
    """:func:`check_rule` with ``"nonneg"``: finite and >= 0."""
    check_rule(name, value, "nonneg", unit)


def check_finite(name: str, value: Any, unit: str = "") -> None:
    """:func:`check_rule` with ``"real"``: finite."""
    check_rule(name, value, "real", unit)


def check_scalar(name: str, value: Any, rule: str = "pos", unit: str = "") -> float:
    """Validate a concrete Python scalar and return it as a float.

    Raises:
        ValueError: for a tracer, a non-number, or a value breaking ``rule``.
    """
    if isinstance(value, bool | str | bytes) or not is_concrete(value):
        raise ValueError(f"{name} must be a number {RULE_TEXT[rule]} {unit}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number {RULE_TEXT[rule]} {unit}".rstrip() + f", got {value!r}"
        ) from None
    if not (math.isfinite(v) and (rule == "real" or v > 0 or (rule == "nonneg" and v >= 0))):
        raise ValueError(_message(name, rule, unit, v))
    return v


def holds(value: jax.Array, rule: str) -> jax.Array:
    """Traceable elementwise test of ``rule`` (``"pos"``, ``"nonneg"``, ``"real"``): bool array
    (jnp; the compiled model's validity mask, :func:`ride_jax._vehicle.vehicle.is_valid`)."""
    return _ok(jnp.asarray(value), rule, jnp.isfinite)


def check_channels(channels, valid: tuple[str, ...]) -> tuple[str, ...]:
    """Output channel names as a tuple (``None``: all of ``valid``), each one of ``valid``.

    Raises:
        ValueError: naming the unknown channel and the valid ones, or for an empty selection.
    """
    if channels is None:
        return valid
    if isinstance(channels, str):
        channels = (channels,)
    channels = tuple(channels)
    for c in channels:
        if c not in valid:
            raise ValueError(f"unknown channel {c!r}; valid channels: {', '.join(valid)}")
    if not channels:
        raise ValueError("channels must name at least one channel")
    return channels


MAX_HISTORY_BYTES = 2 * 1024**3  # 2 GiB of stored time history before a simulation refuses


def warn_if_float32(what: str, why: str, stacklevel: int = 3) -> None:
    """Warn the caller of ``what`` (a public entry point) that it runs in float32 because
    ``jax_enable_x64`` is off, and ``why`` that matters to it."""
    if not jax.config.jax_enable_x64:
        import warnings

        warnings.warn(
            f"{what} runs in float32 (jax_enable_x64 is off), but {why}; call "
            "jax.config.update('jax_enable_x64', True) before any computation",
            UserWarning,
            stacklevel=stacklevel,
        )


def memory_bytes() -> float:
    """This machine's physical memory, bytes (16 GB where the system does not say)."""
    import os

    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 16e9


def check_history_bytes(need: float, max_bytes: float, what: str, hint: str) -> None:
    """Refuse a stored time history of ``need`` bytes over ``max_bytes``.

    Arguments:
        need: bytes the history would take.
        max_bytes: the limit, bytes.
        what: the request in words (``"batch 4 x 20001 samples x 3 channels"``).
        hint: what to do instead (``"use ride_jax.simulate_metrics ..."``).

    Raises:
        ValueError: when ``need > max_bytes``, naming both in GB.
    """
    if need > max_bytes:
        raise ValueError(
            f"the stored history would take {need / 1e9:.3g} GB ({what}), over "
            f"max_bytes={max_bytes / 1e9:.3g} GB; {hint}"
        )
