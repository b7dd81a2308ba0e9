"""Sampling a design space: a batch of vehicles with some fields varied.

**Sampling.** A design space is a tuple of :class:`~ride_jax.Parameter` (a vehicle field, or
some corners of a per-corner field, with bounds and a linear or log scale; ``ParameterRange`` is
an alias; the vocabulary lives in :mod:`ride_jax._design.space`). :func:`sample` draws ``n``
points (grid, uniform random, Latin hypercube, Sobol or Halton) and returns a batched
:class:`~ride_jax.Vehicle` (leading axis ``n`` on every leaf, per-corner fields ``(n, 4)``), the
fields that do not vary broadcast from a base vehicle.

SciPy is imported lazily, only for the ``sobol`` and ``halton`` methods.

"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._vehicle.vehicle import (
    FIELD_NAMES,
    NONLINEAR_CORNER_FIELDS,
    PER_CORNER,
    Vehicle,
    leaf_names,
    paper_vehicle,
)
from .space import (
    Parameter,
    ParameterRange,
    check_field_values,
    parse_range,
)
from .space import (
    parameters as design_space,
)

__all__ = [
    "ParameterRange",
    "METHODS",
    "parse_range",
    "sample",
    "designs_from_values",
    "parameter_values",
]


METHODS = ("lhs", "sobol", "halton", "random", "grid")


def _leaf_names(vehicle: Vehicle) -> list[str]:
    """Field names of a vehicle's leaves, in leaf order (nonlinear fields where set)."""
    if vehicle.occupants:
        names = ", ".join(o.name for o in vehicle.occupants)
        raise ValueError(
            f"batch evaluation (sweep, evaluate, sensitivities) takes vehicles without extra "
            f"occupants, got occupants {names}; evaluate such designs one at a time with "
            "ride_jax.occupant_comfort"
        )
    return leaf_names(vehicle)


def _core_shape(name: str, leaf: Any) -> tuple[int, ...]:
    """Per-design shape of a field: (4,) per corner, (points,) for a damper table, () else."""
    if name in PER_CORNER or name in NONLINEAR_CORNER_FIELDS:
        return (4,)
    if name in FIELD_NAMES:
        return ()
    return (np.shape(leaf)[-1],)


def _resolve(label: str) -> tuple[str, tuple[int, ...] | None]:
    """``(field, corners)`` of a parameter label; corners None for a field with one value."""
    p = Parameter(label, 1.0, 2.0, "linear")
    return p.field, p.corner_index


def _as_ranges(ranges) -> tuple[Parameter, ...]:
    return design_space(ranges)


def _check_n(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n <= 0:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return int(n)


def _check_sample_memory(n: int, d: int) -> None:
    """Refuse, before allocating, a sample whose arrays would not fit in a quarter of memory:
    per design and varied field the unit point, the value and up to four corners (8 bytes each).
    """
    from .._checks import memory_bytes

    need = n * max(d, 1) * 6 * 8
    limit = memory_bytes() / 4
    if need > limit:
        raise ValueError(
            f"n = {n} designs of {d} varied field{'s' if d != 1 else ''} would take "
            f"{need / 1e9:.3g} GB, over the {limit / 1e9:.3g} GB limit (a quarter of this "
            f"machine's memory: n <= {int(limit // (max(d, 1) * 48))}); sample in parts"
        )


def _unit_sample(d: int, n: int, method: str, seed: int) -> np.ndarray:
    """(n', d) points in [0, 1]^d; n' = n except for ``"grid"`` (m^d with m = floor(n^(1/d)))."""
    rng = np.random.default_rng(seed)
    if method == "random":
        return rng.random((n, d))
    if method == "lhs":
        # One point in each of n equal strata per axis, strata paired at random across axes.
        strata = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
        return (strata + rng.random((n, d))) / n
    if method == "grid":
        m = max(int(math.floor(n ** (1.0 / d) + 1e-9)), 1)
        axis = np.linspace(0.0, 1.0, m) if m > 1 else np.array([0.5])
        mesh = np.meshgrid(*([axis] * d), indexing="ij")
        return np.stack([g.ravel() for g in mesh], axis=1)
    from scipy.stats import qmc  # only these two methods need scipy

    if method == "sobol":
        with warnings.catch_warnings():  # balance properties need n = 2^k; any n is still valid
            warnings.simplefilter("ignore", UserWarning)
            return qmc.Sobol(d, scramble=True, seed=rng).random(n)
    return qmc.Halton(d, scramble=True, seed=rng).random(n)


def sample(
    ranges: Sequence[ParameterRange | str] | ParameterRange | str,
    n: int,
    *,
    method: str = "lhs",
    seed: int = 0,
    vehicle: Vehicle | None = None,
) -> Vehicle:
    """Sample a design space: a batch of vehicles with the ranged fields varied.

    Arguments:
        ranges: :class:`ParameterRange` objects (or ``"NAME=LO:HI[:log]"`` strings).
        n: number of designs (>= 1). For ``"grid"``, ``m = floor(n^(1/d))`` points per axis
            (``m^d <= n`` designs, both bounds included; ``m = 1`` takes the midpoint).
        method: ``"lhs"`` (Latin hypercube), ``"sobol"``, ``"halton"`` (scrambled, SciPy),
            ``"random"`` (uniform) or ``"grid"``.
        seed: integer seed (every method but ``"grid"`` is random; the same seed gives the same
            designs).
        vehicle: base design for the fields not varied (default: the paper's vehicle).

    Returns:
        a :class:`~ride_jax.Vehicle` whose leaves are NumPy arrays with a leading axis of the
        number of designs (per-corner fields ``(n, 4)``); fields that do not vary are read-only
        broadcast views of the base vehicle, so they take no memory.

    Raises:
        ValueError: for a bad range (see :class:`ParameterRange`), ``n <= 0``, an ``n`` whose
            arrays would not fit in a quarter of the machine's memory, two ranges setting the
            same field and corner, or an unknown method.
    """
    ranges = _as_ranges(ranges)
    n = _check_n(n)
    _check_sample_memory(n, len(ranges))
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    base = paper_vehicle() if vehicle is None else vehicle
    if not isinstance(base, Vehicle) or base.batch_shape:
        raise ValueError("vehicle must be a single ride_jax.Vehicle")
    u = _unit_sample(len(ranges), n, method, int(seed))
    values = np.stack([r.values(u[:, i]) for i, r in enumerate(ranges)], axis=1)
    return designs_from_values(ranges, values, vehicle=base)


def designs_from_values(
    ranges: Sequence[ParameterRange], values: np.ndarray, *, vehicle: Vehicle | None = None
) -> Vehicle:
    """A batch of vehicles with ``values[:, i]`` set into ``ranges[i]`` (bounds not enforced).

    Arguments:
        ranges: the parameters, (d,).
        values: (n, d) values in the fields' units.
        vehicle: base design (default: the paper's vehicle).

    Returns:
        a batched :class:`~ride_jax.Vehicle` (NumPy leaves), as :func:`sample`.
    """
    ranges = _as_ranges(ranges)
    base = paper_vehicle() if vehicle is None else vehicle
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(ranges):
        raise ValueError(f"values must be (n, {len(ranges)}), got shape {values.shape}")
    n = values.shape[0]
    leaves = {}
    names = _leaf_names(base)
    for name in names:
        leaf = np.asarray(getattr(base, name), dtype=float)
        leaves[name] = np.broadcast_to(leaf, (n, *_core_shape(name, leaf)))
    for r in ranges:
        if r.field not in leaves:
            raise ValueError(
                f"parameter {r.name!r}: the base vehicle has no {r.field} (set it, and what it "
                "needs, on the vehicle)"
            )
    for i, r in enumerate(ranges):
        check_field_values(r.field, values[:, i])
        leaf = leaves[r.field]
        if not leaf.flags.writeable:
            leaf = leaves[r.field] = leaf.copy()
        if r.corner_index is None:
            leaf[:] = values[:, i]
        else:
            leaf[:, list(r.corner_index)] = values[:, i : i + 1]
    for leaf in leaves.values():
        leaf.flags.writeable = False
    return jax.tree.unflatten(jax.tree.structure(base), [leaves[n_] for n_ in names])


def parameter_values(designs: Vehicle, name: str) -> np.ndarray:
    """Values of a parameter label over a batch: the field, or the mean over its corners.

    Returns:
        (n,) array in the field's unit.
    """
    field, corners = _resolve(name)
    arr = np.asarray(getattr(designs, field), dtype=float)
    if corners is None:
        return arr
    return arr[..., list(corners)].mean(axis=-1)


def _shift(vehicle: Vehicle, parameters: tuple[str, ...], delta: jax.Array) -> Vehicle:
    """``vehicle`` with ``delta[j]`` added to the field (and corners) of ``parameters[j]``."""
    changes: dict[str, jax.Array] = {}
    for j, label in enumerate(parameters):
        field, corners = _resolve(label)
        value = changes.get(field, jnp.asarray(getattr(vehicle, field)))
        if corners is None:
            value = value + delta[j]
        else:
            value = value + delta[j] * jnp.zeros(4).at[jnp.array(corners)].set(1.0)
        changes[field] = value
    leaves = [changes.get(n, getattr(vehicle, n)) for n in _leaf_names(vehicle)]
    return jax.tree.unflatten(jax.tree.structure(vehicle), leaves)
