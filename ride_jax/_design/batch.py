"""Batch evaluation: sample a design space, evaluate every design, sensitivities, result tables.

**Sampling.** A design space is a tuple of :class:`~ride_jax.Parameter` (a vehicle field, or
some corners of a per-corner field, with bounds and a linear or log scale; ``ParameterRange`` is
an alias; the vocabulary lives in :mod:`ride_jax._design.space`). :func:`sample` draws ``n``
points (grid, uniform random, Latin hypercube, Sobol or Halton) and returns a batched
:class:`~ride_jax.Vehicle` (leading axis ``n`` on every leaf, per-corner fields ``(n, 4)``), the
fields that do not vary broadcast from a base vehicle.

**Evaluation.** :func:`evaluate` cuts the batch into chunks of one fixed size (the last one padded
by repeating its last design, then trimmed), so memory stays bounded and each chunk runs the same
compiled program. Each chunk is laid out over every device with JAX's own sharding: a
``Mesh`` over ``jax.devices()`` with one axis ``"designs"``, the design axis of every leaf
sharded as ``NamedSharding(mesh, P("designs"))``, road and speed replicated, and the per-design
function (``jax.vmap``) compiled by ``jax.jit`` with those input and output shardings; in
:func:`evaluate` a device with more than ``SUB_CHUNK`` rows of a chunk solves them in ``lax.map``
sub-chunks instead (a ``jax.shard_map``). Designs are independent, so no device talks to another
and the result does not depend on the device count.
On a CPU, ``ride-jax sweep`` first asks jax for one device per core (``request_cpu_devices``),
so that the parts XLA:CPU runs on one core (the grid's LAPACK ``eigh``, its sort) run side by side.
Under ``jax.distributed`` (several hosts) every process builds the same design batch (sampling is
seeded) and ``jax.make_array_from_callback`` hands each process only the rows of its own devices;
the results are gathered back onto every host.

**Metrics** (names for ``metrics=``; the table columns they produce):

- stationary, on an ISO 8608 road (:func:`ride_jax.stationary_rms`): ``seat_aw``, ``head_aw``
  (ISO 2631-1 Wk-weighted r.m.s., m/s^2), ``comfort`` (``sqrt((seat_aw^2 + head_aw^2) / 2)``,
  m/s^2), ``susp_defl_rms`` (``susp_defl_rms_1..4``, m), ``tyre_load_ratio``
  (``tyre_load_ratio_1..4``: r.m.s. dynamic tyre force / static load), ``comfort_band``
  (``comfort_band``: index into :data:`COMFORT_BAND_NAMES` of the main ISO 2631-1 Annex C
  reaction to the seat a_w; the overlapping bands split at the geometric means of their overlaps,
  0.315, 0.561, 0.894, 1.414 and 2.236 m/s^2); ``seat`` (``seat_resonance_hz``: occupied-seat
  resonance, the peak of the floor-to-seat transmissibility, Hz; ``seat_transmissibility_peak``;
  ``seat_factor``: SEAT value, Wk a_w seat / floor; ``floor_aw``: Wk a_w at the seat attachment
  point, m/s^2; :mod:`ride_jax._response.seat`); ``lift_off_probability``
  (``lift_off_probability_1..4``:
  Gaussian probability that the linear tyre is in tension, ``Phi(-1 / tyre_load_ratio)``);
- seat axes (issue 16; ``docs/guides/whole-body.md``): ``seat_aw_x``, ``seat_aw_y`` (Wd-weighted
  r.m.s. of ``seat_acc_x``/``seat_acc_y``, m/s^2), ``seat_aw_z`` (= ``seat_aw``) and
  ``seat_total_value`` (ISO 2631-1 clause 6.5, comfort multipliers 1, 1, 1, m/s^2);
- ``frequencies``: undamped natural frequency of each labelled mode (``f_head_hz`` ...
  ``f_wheel_4_hz``, labels of :data:`ride_jax.MODE_LABELS`), Hz; two nearly coincident wheel
  hops can swap labels under round-off (:func:`ride_jax.labelled_frequencies`);
- ``feasible`` (needs ``problem=``, a :class:`~ride_jax.DesignProblem`): ``constraint_max`` (the
  largest normalised constraint of ``problem.constraint_values``) and ``feasible`` (1 iff every
  constraint is <= 0); the constraints use the problem's own scenarios (one on the drive's own
  road and speed takes the drive's solve: each design is solved once);
- always: ``valid`` (1 iff every design field and every metric of the row is finite; an invalid
  design, which the model turns into NaN, gets NaN in every metric column, ``feasible`` 0 and
  ``comfort_band`` -1, and the other rows are unaffected);
- time domain, any road (:func:`ride_jax.simulate_metrics`, streaming, no history stored):
  ``<channel>_rms`` and ``<channel>_peak`` for a channel of :data:`ride_jax.CHANNELS` (and, for
  designs with nonlinear elements, of :data:`ride_jax.NONLINEAR_CHANNELS`:
  ``bump_stop_force_1_peak``, ``lift_off_1_rms`` ...), in the channel's unit, over
  ``t >= drive.t_start``;
- ``time_metrics``: the nonlinear simulation's design metrics (:func:`ride_jax.time_metrics`),
  columns ``time_<name>`` (``time_seat_aw``, ``time_seat_vdv``, ``time_seat_peak_acc``, and per
  corner ``time_bump_stop_force_peak_1`` .. ``_4``, ``time_lift_off_fraction_1`` ...), on the
  drive's road (a random road realised with ``drive.seed``: the same road for every design).

**Nonlinear designs** (stops, lift-off, damper tables, semi-active: ``ride_jax.has_nonlinear``)
are simulated by the nonlinear solver in every time-domain metric; the stationary metrics and
``frequencies`` of such designs are those of the linear model (``c_susp``, no stops, no
lift-off), and :func:`evaluate` warns so. ``feasible`` uses the problem's own domain.

**Sensitivities.** :func:`sensitivities` returns per-design gradients ``d metric / d parameter``
(``jax.jacfwd`` of the stationary metrics, vmapped and chunked like :func:`evaluate`) and
elasticities ``d ln metric / d ln parameter``. A parameter that names several corners moves them
together, so its gradient is the sum of the corners' partial derivatives.

SciPy is imported lazily, only for the ``sobol`` and ``halton`` methods.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from .. import _programs
from .._comfort.metrics import ANNEX_C_BANDS, MAIN_BAND_EDGES
from .._io import atomic_path, check_writable_dir
from .._model.assembly import CHANNELS, as_model, static_equilibrium
from .._model.modes import MODE_LABELS, labelled_frequencies
from .._response.lift_off import lift_off_probability
from .._response.nonlinear import ALL_CHANNELS
from .._response.seat import resonance_jit as seat_resonance
from .._road.roads import ISO8608Road
from .._vehicle.vehicle import (
    FIELD_NAMES,
    NONLINEAR_CORNER_FIELDS,
    PER_CORNER,
    Vehicle,
    has_nonlinear,
    leaf_names,
    paper_vehicle,
)
from .progress import Progress
from .space import (
    Condition,
    Drive,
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
    "Drive",
    "METHODS",
    "METRICS",
    "COMFORT_BAND_NAMES",
    "parse_range",
    "sample",
    "parameter_values",
    "evaluate",
    "sensitivities",
    "Sensitivities",
    "write_table",
    "metric_columns",
    "pareto_front",
    "read_table",
]

METHODS = ("lhs", "sobol", "halton", "random", "grid")
STATIONARY = (
    "seat_aw",
    "head_aw",
    "comfort",
    "susp_defl_rms",
    "tyre_load_ratio",
    "comfort_band",
    "seat",
    "lift_off_probability",
)
# Issue 16: the seat's three ISO 2631-1 axes (x, y Wd; z Wk) and their comfort total value.
SEAT_AXIS_METRICS = ("seat_aw_x", "seat_aw_y", "seat_aw_z", "seat_total_value")
STATIONARY = (*STATIONARY, *SEAT_AXIS_METRICS)
METRICS = (*STATIONARY, "frequencies", "feasible", "time_metrics")
DEFAULT_METRICS = (
    "seat_aw",
    "head_aw",
    "comfort",
    "susp_defl_rms",
    "tyre_load_ratio",
    "frequencies",
    "comfort_band",
    "seat",
    "lift_off_probability",
)
# Designs per chunk of evaluate and sensitivities (and the sweep command's --chunk): about half
# the peak memory of 8192 at the same throughput on CPU (BENCHMARKS.md, the 1 000 000-design run).
DEFAULT_CHUNK = 2048
# ISO 2631-1 Annex C main reactions: band i is [_BAND_EDGES[i], _BAND_EDGES[i + 1]) m/s^2, the
# boundaries at the geometric means of the overlapping Annex C ranges (the nearest band centre on
# a log scale), as ride_jax.comfort_band's main reaction.
COMFORT_BAND_NAMES = tuple(name for name, _, _ in ANNEX_C_BANDS)
_BAND_EDGES = (0.0, *MAIN_BAND_EDGES)
_MODE_COLUMNS = tuple(f"f_{label.replace(' ', '_')}_hz" for label in MODE_LABELS)
_TD_SUFFIXES = ("_rms", "_peak")
_SEAT_COLUMNS = ("seat_resonance_hz", "seat_transmissibility_peak", "seat_factor", "floor_aw")
_TIME_SCALARS = ("seat_aw", "head_aw", "seat_vdv", "seat_peak_acc")
_TIME_COLUMNS = (
    *(f"time_{n}" for n in _TIME_SCALARS),
    *(
        f"time_{n}_{c}"
        for n in (
            "susp_defl_rms",
            "susp_defl_peak",
            "tyre_force_rms",
            "static_tyre_load",
            "tyre_load_ratio",
            "tyre_load_min",
            "bump_stop_force_peak",
            "rebound_stop_force_peak",
            "lift_off_fraction",
            "lift_off_smooth",
        )
        for c in range(1, 5)
    ),
)


# --- design space --------------------------------------------------------------------------------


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
        ValueError: for a bad range (see :class:`ParameterRange`), ``n <= 0``, two ranges setting
            the same field and corner, or an unknown method.
    """
    ranges = _as_ranges(ranges)
    n = _check_n(n)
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


# --- the operating condition ---------------------------------------------------------------------


def _as_drive(scenario: Any) -> Condition:
    if isinstance(scenario, Condition):
        return scenario
    raise ValueError(
        f"scenario must be a ride_jax.Condition (Drive, Scenario), got {type(scenario).__name__}"
    )


# --- metrics ------------------------------------------------------------------------------------


def metric_columns(metric: str) -> tuple[str, ...]:
    """Table columns produced by one metric name (see the module docstring).

    Raises:
        ValueError: for an unknown metric.
    """
    if metric in ("seat_aw", "head_aw", "comfort", "comfort_band", *SEAT_AXIS_METRICS):
        return (metric,)
    if metric in ("susp_defl_rms", "tyre_load_ratio", "lift_off_probability"):
        return tuple(f"{metric}_{c}" for c in range(1, 5))
    if metric == "seat":
        return _SEAT_COLUMNS
    if metric == "frequencies":
        return _MODE_COLUMNS
    if metric == "feasible":
        return ("constraint_max", "feasible")
    if metric == "time_metrics":
        return _TIME_COLUMNS
    for suffix in _TD_SUFFIXES:
        if metric.endswith(suffix) and metric[: -len(suffix)] in ALL_CHANNELS:
            return (metric,)
    raise ValueError(
        f"unknown metric {metric!r}; valid: {', '.join(METRICS)}, or <channel>_rms / "
        f"<channel>_peak for a channel of ride_jax.CHANNELS ({', '.join(CHANNELS)}) or, for "
        "nonlinear designs, ride_jax.NONLINEAR_CHANNELS"
    )


def _time_columns(m: Any) -> dict[str, jax.Array]:
    """The ``time_metrics`` columns of a :class:`ride_jax.TimeMetrics` (batched)."""
    out = {}
    for field in dataclasses.fields(m):
        value = getattr(m, field.name)
        if field.name in _TIME_SCALARS:
            out[f"time_{field.name}"] = value
        else:
            for c in range(1, 5):
                out[f"time_{field.name}_{c}"] = value[..., c - 1]
    return out


def _check_metrics(metrics, problem) -> tuple[str, ...]:
    if isinstance(metrics, str):
        metrics = tuple(m.strip() for m in metrics.split(",") if m.strip())
    metrics = tuple(dict.fromkeys(metrics))  # keep order, drop repeats
    if not metrics:
        raise ValueError("metrics must name at least one metric")
    for m in metrics:
        metric_columns(m)
    if "feasible" in metrics and problem is None:
        raise ValueError("metric 'feasible' needs problem= (a ride_jax.DesignProblem)")
    return metrics


def _is_time_domain(metric: str) -> bool:
    return metric == "time_metrics" or (metric.endswith(_TD_SUFFIXES) and metric not in METRICS)


def _stationary_columns(
    vehicle, road, speed, metrics, problem, shared=None
) -> dict[str, jax.Array]:
    """Columns of the stationary metrics of one design (plain jnp: jit, vmap, jacfwd).

    The model is assembled once and every metric (the problem's too, in the frequency domain)
    takes it: one assembly in the traced program instead of one per metric. ``shared``: the
    index of the problem's scenario on this very road and speed (:func:`_shared_scenario`), or
    None (always None without ``"feasible"``). That scenario's ride metrics then come from the
    sweep's own solve (every channel they need is added to it): each design is solved once.
    """
    from .._response.frequency import GRID, METRIC_CHANNELS, model_ride_metrics, stationary_rms

    model = as_model(vehicle)
    channels: list[str] = []
    weights: list[str | None] = []
    if any(m in metrics for m in ("seat_aw", "head_aw", "comfort", "comfort_band")):
        channels += ["seat_acc", "head_acc"]
        weights += ["Wk", "Wk"]
    if "susp_defl_rms" in metrics:
        channels += [f"susp_defl_{c}" for c in range(1, 5)]
        weights += [None] * 4
    if "tyre_load_ratio" in metrics or "lift_off_probability" in metrics:
        channels += [f"tyre_force_{c}" for c in range(1, 5)]
        weights += [None] * 4
    if "seat" in metrics:
        if "seat_acc" not in channels:
            channels.append("seat_acc")
            weights.append("Wk")
        channels.append("floor_acc")
        weights.append("Wk")
    out: dict[str, jax.Array] = {}
    known = None
    if shared is not None:
        more = [(c, w) for c, w in zip(channels, weights, strict=True) if c not in METRIC_CHANNELS]
        names, wts = tuple(c for c, _ in more), tuple(w for _, w in more)
        # GRID and the sparse solve: what DesignProblem.scenario_metrics takes (ride_metrics'
        # defaults), so the shared metrics are the problem's own.
        ride, rms = model_ride_metrics(model, road, speed, GRID, "sparse", names, wts)
        known = {shared: ride}
        at = {c: rms[i] for i, c in enumerate((*METRIC_CHANNELS, *names))}
    elif channels:
        rms = stationary_rms(
            model, road, speed=speed, channels=tuple(channels), weightings=tuple(weights)
        )
        at = {c: rms[i] for i, c in enumerate(channels)}
    if channels:
        if "seat_aw" in metrics:
            out["seat_aw"] = at["seat_acc"]
        if "head_aw" in metrics:
            out["head_aw"] = at["head_acc"]
        if "comfort" in metrics:
            out["comfort"] = jnp.sqrt(0.5 * (at["seat_acc"] ** 2 + at["head_acc"] ** 2))
        if "susp_defl_rms" in metrics:
            for c in range(1, 5):
                out[f"susp_defl_rms_{c}"] = at[f"susp_defl_{c}"]
        if "tyre_load_ratio" in metrics or "lift_off_probability" in metrics:
            static = static_equilibrium(model).tyre_load
            for c in range(1, 5):
                ratio = at[f"tyre_force_{c}"] / static[c - 1]
                if "tyre_load_ratio" in metrics:
                    out[f"tyre_load_ratio_{c}"] = ratio
                if "lift_off_probability" in metrics:
                    out[f"lift_off_probability_{c}"] = lift_off_probability(ratio)
        if "seat" in metrics:
            f_res, peak = seat_resonance(model)
            out["seat_resonance_hz"] = f_res
            out["seat_transmissibility_peak"] = peak
            out["seat_factor"] = at["seat_acc"] / at["floor_acc"]
            out["floor_aw"] = at["floor_acc"]
        if "comfort_band" in metrics:
            edges = jnp.asarray(_BAND_EDGES[1:])
            out["comfort_band"] = jnp.sum(at["seat_acc"] >= edges).astype(jnp.int32)
    out.update(_seat_axis_columns(model, road, speed, metrics))
    if "frequencies" in metrics:
        freq = labelled_frequencies(model)
        for i, col in enumerate(_MODE_COLUMNS):
            out[col] = freq[i]
    if "feasible" in metrics:
        design = model if problem.domain == "frequency" else vehicle
        g = problem.evaluate_with_metrics(design, known=known)[1]
        out["constraint_max"] = jnp.max(g)
        out["feasible"] = jnp.all(g <= 0.0)
    return out


def _seat_axis_columns(vehicle, road, speed, metrics) -> dict[str, jax.Array]:
    """Columns of :data:`SEAT_AXIS_METRICS` (one stationary solve of the three seat axes)."""
    if not any(m in metrics for m in SEAT_AXIS_METRICS):
        return {}
    from .._response.whole_body import seat_axes_aw, seat_total_value

    aw = seat_axes_aw(vehicle, road, speed=speed)
    values = {"seat_aw_x": aw[0], "seat_aw_y": aw[1], "seat_aw_z": aw[2]}
    values["seat_total_value"] = seat_total_value(aw)
    return {m: values[m] for m in SEAT_AXIS_METRICS if m in metrics}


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


# --- devices and compiled programs ----------------------------------------------------------------

# A batch command splits a CPU into one jax device per core, at most this many (each device then
# keeps at least 256 designs of a default chunk). XLA:CPU spreads a program's large fusions over
# the cores, but runs its LAPACK calls (the quadrature grid's eigh), its sorts and its small
# fusions on one; one device per core runs the chunk's shards side by side (BENCHMARKS.md, two
# cores, with the sub-chunks below: a million designs 1.09x faster on jaxlib 0.12.1 and 1.25x on
# 0.9.2; 1.48x and 1.16x in whole chunks).
MAX_CPU_DEVICES = DEFAULT_CHUNK // 256


def cpu_device_count() -> int:
    """The CPU devices a batch command asks for: one per usable core, at most
    :data:`MAX_CPU_DEVICES`."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cores or 1, MAX_CPU_DEVICES))


def request_cpu_devices() -> int | None:
    """Ask jax for one CPU device per usable core (at most :data:`MAX_CPU_DEVICES`), for a batch.

    Returns the count asked for, or None where the count is left as it is: the user (or a parent
    process) chose one (``jax_num_cpu_devices``, which jax also reads from
    ``JAX_NUM_CPU_DEVICES``, or ``--xla_force_host_platform_device_count`` in ``XLA_FLAGS``), or
    jax's backend has started (its devices are fixed then). Only the CPU's devices change: on a
    GPU machine ``jax.devices()`` is still the GPUs.
    """
    if (
        jax.config.jax_num_cpu_devices != -1
        or "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", "")
    ):
        return None
    count = cpu_device_count()
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # jax's backend has started: its device count is fixed
        return None
    return count


@functools.cache
def _mesh(device_ids: tuple[int, ...]) -> Mesh:
    by_id = {d.id: d for d in jax.devices()}
    return Mesh(np.array([by_id[i] for i in device_ids]), ("designs",))


@functools.cache
def _program(
    kind: str, metrics: tuple[str, ...], parameters: tuple[str, ...], problem, ids, shared
):
    """The jitted, sharded per-chunk program (one per configuration; jit caches per shape);
    ``shared`` as :func:`_stationary_columns`."""
    mesh = _mesh(ids)
    rows = NamedSharding(mesh, P("designs"))
    replicated = NamedSharding(mesh, P())

    if kind == "metrics":

        def one(vehicle, road, speed):
            return _stationary_columns(vehicle, road, speed, metrics, problem, shared)

    else:

        def one(vehicle, road, speed):
            def f(delta):
                cols = _stationary_columns(
                    _shift(vehicle, parameters, delta), road, speed, metrics, problem
                )
                return jnp.stack([cols[c] for m in metrics for c in metric_columns(m)])

            zero = jnp.zeros(len(parameters))
            return f(zero), jax.jacfwd(f)(zero)

    def per_chunk(vehicle, road, speed):
        local = jax.tree.leaves(vehicle)[0].shape[0] // len(ids)  # a device's rows
        # The sensitivities' forward-mode Jacobian in sub-chunks ran 1.2-1.3x faster but
        # compiled 0.9-1.4 s longer, more than it saves below some 25 000 designs: whole.
        size = _sub_chunk(local) if kind == "metrics" else local
        if size == local:  # one vmap, laid out over the devices by the shardings
            return jax.vmap(one, in_axes=(0, None, None))(vehicle, road, speed)

        def on_device(v, r, s):
            return jax.lax.map(lambda x: one(x, r, s), v, batch_size=size)

        return jax.shard_map(
            on_device, mesh=mesh, in_specs=(P("designs"), P(), P()), out_specs=P("designs")
        )(vehicle, road, speed)

    return jax.jit(per_chunk, in_shardings=(rows, replicated, replicated), out_shardings=rows)


# The most designs a device solves at once in :func:`evaluate`: its rows of a chunk go through
# ``lax.map`` in sub-chunks of at most this many. Against one ``vmap`` of a device's 2 048
# designs the stationary a_w ran 14 % faster on jaxlib 0.12.1 and 0.9.2, with a quarter of the
# temporaries (BENCHMARKS.md, fourteenth session).
SUB_CHUNK = 512


def _sub_chunk(local: int) -> int:
    """``lax.map``'s batch size for a device's ``local`` designs: all of them up to
    :data:`SUB_CHUNK`, else the largest divisor of ``local`` up to it (no remainder, whose
    program would be compiled apart), or all of them where that divisor is under a quarter of
    it."""
    if local <= SUB_CHUNK:
        return local
    size = max(d for d in range(1, SUB_CHUNK + 1) if local % d == 0)
    return size if 4 * size >= SUB_CHUNK else local


def _fingerprint(kind: str, metrics, parameters, problem, ids, shared) -> list | None:
    """What determines :func:`_program`'s program beyond its arguments' shapes, or None (then
    ``exported_call`` traces every call).

    Tracing and lowering a small sweep's program took 9-10 of its 16 s (a warm command). Only
    in one process (under jax.distributed every process traces its own), and only with a
    problem whose data determines it (:meth:`ride_jax.DesignProblem.fingerprint`).
    """
    if jax.process_count() > 1:
        return None
    data = None if problem is None else problem.fingerprint()
    if problem is not None and data is None:
        return None
    return ["sweep", kind, list(metrics), list(parameters), data, len(ids), shared]


def _shared_scenario(problem, drive: Condition) -> int | None:
    """Index of the frequency-domain ``problem``'s first scenario on the drive's own road and
    speed, or None: its ride metrics are then the sweep's own (:func:`_stationary_columns`).

    The default sweep's feasibility is the standard problem's limits on the sweep's condition;
    computing its ride metrics again cost as much as every other metric together (a second
    solve of each design)."""
    from .._response.frequency import ride_metrics

    # Only a plain frequency-domain DesignProblem: a subclass may compute its metrics its own
    # way (DesignProblem.fingerprint's rule, asked rather than repeated).
    if problem is None or problem.fingerprint() is None:
        return None
    if problem.frequency_metrics is not ride_metrics:  # not the metrics the sweep solves
        return None
    road, speed = jax.tree.flatten(drive.road), np.asarray(drive.speed, dtype=float)
    for i, s in enumerate(problem.scenarios):
        other = jax.tree.flatten(s.road)
        if (
            other[1] == road[1]
            and all(np.array_equal(a, b) for a, b in zip(other[0], road[0], strict=True))
            and np.array_equal(np.asarray(s.speed, dtype=float), speed)
        ):
            return i
    return None


def _check_devices(devices) -> tuple:
    if devices is None:
        return tuple(jax.devices())
    devices = tuple(devices)
    if not devices:
        raise ValueError("devices must list at least one jax device")
    return devices


def _chunk_size(chunk: Any, n: int, n_dev: int) -> int:
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk <= 0:
        raise ValueError(f"chunk must be an integer >= 1 (designs per chunk), got {chunk!r}")
    size = min(int(chunk), n)
    return -(-size // n_dev) * n_dev  # a multiple of the device count: equal shards


def _host_leaves(designs: Vehicle) -> tuple[list[np.ndarray], int]:
    if not isinstance(designs, Vehicle):
        raise ValueError(
            f"designs must be a batched ride_jax.Vehicle, got {type(designs).__name__}"
        )
    shape = designs.batch_shape
    if len(shape) != 1:
        raise ValueError(
            f"designs must have one batch axis (n designs), got batch shape {shape}; "
            "use ride_jax.sample, or reshape the leaves"
        )
    n = shape[0]
    leaves = []
    for name in _leaf_names(designs):
        leaf = np.asarray(getattr(designs, name), dtype=float)
        core = _core_shape(name, leaf)
        if leaf.shape != (n, *core):
            leaf = np.broadcast_to(leaf, (n, *core))
        leaves.append(leaf)
    if n == 0:
        raise ValueError("designs is empty (0 designs)")
    return leaves, n


def _chunk(leaves: list[np.ndarray], start: int, size: int, n: int) -> list[np.ndarray]:
    """Rows ``start:start+size``, the tail padded by repeating the last design."""
    stop = min(start + size, n)
    out = []
    for leaf in leaves:
        part = leaf[start:stop]
        if stop - start < size:
            pad = np.broadcast_to(leaf[stop - 1], (size - (stop - start), *leaf.shape[1:]))
            part = np.concatenate([part, pad])
        out.append(np.ascontiguousarray(part))
    return out


def _put(leaves: list[np.ndarray], sharding: NamedSharding, treedef) -> Vehicle:
    """A sharded global batch; each process materialises only its own devices' rows."""
    arrays = [
        jax.make_array_from_callback(leaf.shape, sharding, lambda idx, leaf=leaf: leaf[idx])
        for leaf in leaves
    ]
    return jax.tree.unflatten(treedef, arrays)


def _to_host(tree):
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return jax.tree.map(np.asarray, multihost_utils.process_allgather(tree, tiled=True))
    return jax.tree.map(np.asarray, tree)


# --- evaluate ------------------------------------------------------------------------------------


def check_output_path(out) -> Path | None:
    if out is None:
        return None
    path = Path(out)
    if path.suffix.lower() not in (".csv", ".npz"):
        raise ValueError(f"output path {str(out)!r} must end in .csv or .npz")
    check_writable_dir(path)
    return path


def evaluate(
    designs: Vehicle,
    scenario: Drive | Any | None = None,
    *,
    metrics: Sequence[str] | str = DEFAULT_METRICS,
    problem: Any = None,
    parameters: Sequence[str] = (),
    chunk: int = DEFAULT_CHUNK,
    devices: Sequence[Any] | None = None,
    progress: bool = True,
    out: str | os.PathLike | None = None,
) -> dict[str, np.ndarray]:
    """Evaluate every design of a batch on one drive: a table with one row per design.

    Chunked (fixed chunk shape, the last chunk padded), compiled once per configuration and
    chunk shape, and sharded over ``devices`` along the design axis (module docstring).

    Arguments:
        designs: a batched :class:`~ride_jax.Vehicle`, one leading axis of n designs
            (:func:`sample`).
        scenario: a :class:`Drive` or a :class:`ride_jax.Scenario`; default ``Drive()`` (ISO 8608
            class C, 80 km/h).
        metrics: metric names (module docstring), or one comma-separated string.
        problem: a :class:`ride_jax.DesignProblem`, needed for ``"feasible"``.
        parameters: parameter labels (``ParameterRange.name``) to put first in the table, each
            the field's value (mean over its corners), in its unit.
        chunk: designs per chunk (rounded up to a multiple of the device count; at most n). The
            default (``DEFAULT_CHUNK``, 2048) peaks at about half the memory of 8192 at the same
            throughput on CPU (BENCHMARKS.md); on a GPU a larger chunk may fill the device
            better.
        devices: jax devices to shard over; default ``jax.devices()`` (every host's under
            ``jax.distributed``). A CPU is one jax device unless jax is asked for more before
            its first computation (``jax.config.update("jax_num_cpu_devices", os.cpu_count())``;
            ``ride-jax sweep`` asks for one per core).
        progress: draw a progress bar on stderr.
        out: write the table to this ``.csv`` or ``.npz`` file (atomically; the folder is checked
            before any work).

    Returns:
        dict column name -> NumPy array (n,): the parameters, then the metrics' columns.

    Raises:
        ValueError: for an unknown metric or parameter, a stationary metric on a road that is
            not ISO 8608, bad chunk or designs, an output path with another suffix or in a
            missing or read-only folder. A NaN in a result is reported with a warning.
    """
    drive = Drive() if scenario is None else _as_drive(scenario)
    metrics = _check_metrics(metrics, problem)
    parameters = tuple(parameters)
    for p in parameters:
        _resolve(p)
    path = check_output_path(out)
    leaves, n = _host_leaves(designs)
    devices = _check_devices(devices)
    size = _chunk_size(chunk, n, len(devices))
    stationary = tuple(m for m in metrics if not _is_time_domain(m))
    timed = tuple(m for m in metrics if _is_time_domain(m))
    needs_iso = [m for m in stationary if m in STATIONARY]
    if needs_iso and not isinstance(drive.road, ISO8608Road):
        raise ValueError(
            f"metric {needs_iso[0]!r} is stationary and needs an ISO 8608 road, got "
            f"{type(drive.road).__name__}; use time-domain metrics such as seat_acc_rms"
        )

    if has_nonlinear(designs) and any(m in STATIONARY or m == "frequencies" for m in stationary):
        warnings.warn(
            "the designs have nonlinear elements: the stationary metrics and frequencies are "
            "those of the linear model (c_susp, no stops, no lift-off); time-domain metrics "
            "(time_metrics, <channel>_rms) simulate them",
            UserWarning,
            stacklevel=2,
        )
    table: dict[str, np.ndarray] = {p: parameter_values(designs, p) for p in parameters}
    columns = {c: None for m in metrics for c in metric_columns(m)}
    results: dict[str, np.ndarray] = {}
    ids = tuple(d.id for d in devices)
    rows = NamedSharding(_mesh(ids), P("designs"))
    treedef = jax.tree.structure(designs)
    shared = _shared_scenario(problem, drive) if "feasible" in stationary else None
    program = _program("metrics", stationary, (), problem, ids, shared) if stationary else None
    fingerprint = _fingerprint("metrics", stationary, (), problem, ids, shared)
    td_channels = tuple(dict.fromkeys(m.rsplit("_", 1)[0] for m in timed if m != "time_metrics"))
    key = jax.random.key(drive.seed) if isinstance(drive.road, ISO8608Road) else None
    speed = jnp.asarray(drive.speed, dtype=float)
    with Progress(n, "evaluate", unit="designs", enabled=progress) as bar:
        for start in range(0, n, size):
            stop = min(start + size, n)
            batch = _put(_chunk(leaves, start, size, n), rows, treedef)
            part: dict[str, Any] = {}
            if program is not None:
                args = (batch, drive.road, speed)
                part.update(_programs.call(program, args, fingerprint=fingerprint))
            if td_channels:
                from .._response.simulate import simulate_metrics

                res = simulate_metrics(
                    batch,
                    drive.road,
                    speed=drive.speed,
                    duration=drive.duration,
                    dt=drive.dt,
                    key=key,
                    channels=td_channels,
                    t_start=drive.t_start,
                )
                for m in timed:
                    if m != "time_metrics":
                        ch, stat = m.rsplit("_", 1)
                        part[m] = (res.rms if stat == "rms" else res.peak)[ch]
            if "time_metrics" in timed:
                from .._response.nonlinear import time_metrics

                part.update(
                    _time_columns(
                        time_metrics(
                            batch,
                            drive.road,
                            speed=drive.speed,
                            duration=drive.duration,
                            dt=drive.dt,
                            key=key,
                            t_start=drive.t_start,
                        )
                    )
                )
            for col, value in _to_host(part).items():
                if col not in results:
                    results[col] = np.empty(n, dtype=value.dtype)
                results[col][start:stop] = value[: stop - start]
            bar.update(stop - start)
    for col in columns:
        table[col] = results[col]
    _mark_valid(table, leaves, tuple(columns))
    _warn_nan(table)
    if path is not None:
        write_table(table, path)
    return table


def _mark_valid(
    table: dict[str, np.ndarray], leaves: Sequence[np.ndarray], columns: tuple[str, ...]
) -> None:
    """Add the ``valid`` column and blank the metrics of invalid rows (in place).

    A row is valid iff every design field is finite and every metric column is finite. The
    model gives NaN for an invalid design (negative mass, stiffness, ...); one NaN metric makes
    the whole row NaN, so no finite number of an invalid design reaches a table. ``feasible`` of
    an invalid row is 0.
    """
    n = len(next(iter(table.values()))) if table else leaves[0].shape[0]
    valid = np.ones(n, dtype=bool)
    for leaf in leaves:
        valid &= np.all(np.isfinite(leaf.reshape(n, -1)), axis=1)
    floats = [c for c in columns if np.issubdtype(table[c].dtype, np.floating)]
    for col in floats:
        valid &= np.isfinite(table[col])
    if not valid.all():
        for col in floats:
            table[col] = np.where(valid, table[col], np.nan)
        if "feasible" in table:
            table["feasible"] = table["feasible"] & valid
        if "comfort_band" in table:
            table["comfort_band"] = np.where(valid, table["comfort_band"], -1)
    table["valid"] = valid


def _warn_nan(table: Mapping[str, np.ndarray]) -> None:
    valid = table.get("valid")
    if valid is not None and not valid.all():
        bad = ~valid
        warnings.warn(
            f"{int(bad.sum())} design(s) gave non-finite metrics (an invalid design, or one the "
            f"model cannot evaluate), first at row {int(np.argmax(bad))}; their rows hold NaN "
            "and valid = 0",
            RuntimeWarning,
            stacklevel=3,
        )


# --- sensitivities -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Sensitivities:
    """Per-design derivatives of metrics with respect to parameters.

    Attributes:
        metrics: metric column names, (m,).
        parameters: parameter labels, (p,).
        values: (n, m) metric values.
        parameter_values: (n, p) parameter values (mean over the parameter's corners).
        gradient: (n, m, p) ``d metric / d parameter`` (metric unit per parameter unit).
        elasticity: (n, m, p) ``d ln metric / d ln parameter`` (dimensionless).
    """

    metrics: tuple[str, ...]
    parameters: tuple[str, ...]
    values: np.ndarray
    parameter_values: np.ndarray
    gradient: np.ndarray
    elasticity: np.ndarray

    def to_table(self) -> dict[str, np.ndarray]:
        """Columns: the parameters, the metrics, ``grad_<metric>_wrt_<parameter>`` and
        ``elast_<metric>_wrt_<parameter>``."""
        table = {p: self.parameter_values[:, j] for j, p in enumerate(self.parameters)}
        table.update({m: self.values[:, i] for i, m in enumerate(self.metrics)})
        for kind, arr in (("grad", self.gradient), ("elast", self.elasticity)):
            for i, m in enumerate(self.metrics):
                for j, p in enumerate(self.parameters):
                    table[f"{kind}_{m}_wrt_{p}"] = arr[:, i, j]
        return table


_SENSITIVE = ("seat_aw", "head_aw", "comfort", "susp_defl_rms", "tyre_load_ratio", "frequencies")
_SENSITIVE = (*_SENSITIVE, *SEAT_AXIS_METRICS)


def sensitivities(
    designs: Vehicle,
    scenario: Drive | Any | None = None,
    *,
    metrics: Sequence[str] | str = ("seat_aw", "head_aw"),
    parameters: Sequence[str],
    chunk: int = DEFAULT_CHUNK,
    devices: Sequence[Any] | None = None,
    progress: bool = False,
) -> Sensitivities:
    """Gradients and elasticities of stationary metrics for every design of a batch.

    ``jax.jacfwd`` of the metrics with respect to one additive shift per parameter (moving all
    its corners together), vmapped, chunked and sharded as :func:`evaluate`. The elasticity is
    ``gradient * parameter / metric``.

    Arguments:
        designs: a batched :class:`~ride_jax.Vehicle` (one leading axis).
        scenario: a :class:`Drive` with an ISO 8608 road, or a :class:`ride_jax.Scenario`.
        metrics: any of ``seat_aw``, ``head_aw``, ``comfort``, ``susp_defl_rms``,
            ``tyre_load_ratio``, ``frequencies`` (expanded to their columns).
        parameters: parameter labels (``k_susp``, ``k_susp_front``, ``c_seat`` ...).
        chunk, devices, progress: as :func:`evaluate`.

    Returns:
        :class:`Sensitivities`.

    Raises:
        ValueError: for an unknown or non-differentiable metric, an unknown parameter, a road
            that is not ISO 8608, or bad designs or chunk.
    """
    drive = Drive() if scenario is None else _as_drive(scenario)
    names = _check_metrics(metrics, None)
    for m in names:
        if m not in _SENSITIVE:
            raise ValueError(
                f"sensitivities of metric {m!r} are not available; valid: {', '.join(_SENSITIVE)}"
            )
    if isinstance(parameters, str):
        parameters = (parameters,)
    parameters = tuple(parameters)
    if not parameters:
        raise ValueError("parameters must name at least one parameter")
    for p in parameters:
        _resolve(p)
    _as_ranges([ParameterRange(p, 1.0, 2.0) for p in parameters])  # no field set twice
    if not isinstance(drive.road, ISO8608Road):
        raise ValueError(
            f"sensitivities need an ISO 8608 road (stationary metrics), got "
            f"{type(drive.road).__name__}"
        )
    leaves, n = _host_leaves(designs)
    devices = _check_devices(devices)
    size = _chunk_size(chunk, n, len(devices))
    columns = tuple(c for m in names for c in metric_columns(m))
    ids = tuple(d.id for d in devices)
    rows = NamedSharding(_mesh(ids), P("designs"))
    treedef = jax.tree.structure(designs)
    program = _program("sensitivities", names, parameters, None, ids, None)
    fingerprint = _fingerprint("sensitivities", names, parameters, None, ids, None)
    speed = jnp.asarray(drive.speed, dtype=float)
    values = np.empty((n, len(columns)))
    grad = np.empty((n, len(columns), len(parameters)))
    with Progress(n, "sensitivities", unit="designs", enabled=progress) as bar:
        for start in range(0, n, size):
            stop = min(start + size, n)
            batch = _put(_chunk(leaves, start, size, n), rows, treedef)
            args = (batch, drive.road, speed)
            v, g = _to_host(_programs.call(program, args, fingerprint=fingerprint))
            values[start:stop] = v[: stop - start]
            grad[start:stop] = g[: stop - start]
            bar.update(stop - start)
    pvals = np.stack([parameter_values(designs, p) for p in parameters], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        elasticity = grad * pvals[:, None, :] / values[:, :, None]
    return Sensitivities(columns, parameters, values, pvals, grad, elasticity)


def pareto_front(x: np.ndarray, y: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Indices of the designs no other design beats in both ``x`` and ``y`` (both minimised).

    Arguments:
        x, y: (n,) objectives (e.g. seat a_w and r.m.s. tyre-load ratio).
        mask: (n,) bool, the designs allowed on the front (e.g. the feasible ones); default all.

    Returns:
        indices into the inputs, sorted by increasing ``x`` (then ``y`` decreasing along the
        front); empty if no design is allowed.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return idx
    idx = idx[np.lexsort((y[idx], x[idx]))]  # by x, ties by y
    best = np.minimum.accumulate(y[idx])
    # A design is on the front iff its y is strictly below every y of a design with smaller x.
    on = np.concatenate([[True], y[idx][1:] < best[:-1]])
    return idx[on]


# --- tables --------------------------------------------------------------------------------------


def write_table(table: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Write a table (column name -> (n,) array) to ``.csv`` or ``.npz``, atomically.

    CSV: a header line of the column names, then one row per design; floats with 17 significant
    digits (they read back exactly), integer and boolean columns as integers.

    Raises:
        ValueError: for another suffix, columns of unequal length, or a missing or read-only
            folder (no file is left behind on any failure).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise ValueError(f"output path {str(path)!r} must end in .csv or .npz")
    cols = {k: np.asarray(v) for k, v in table.items()}
    lengths = {v.shape for v in cols.values()}
    if len(lengths) > 1 or any(len(s) != 1 for s in lengths):
        raise ValueError(f"table columns must all be (n,) arrays, got shapes {sorted(lengths)}")
    for name in cols:
        if "," in name or "\n" in name:
            raise ValueError(f"column name {name!r} cannot hold a comma or a newline")
    with atomic_path(path, what="table") as tmp, open(tmp, "wb") as fh:
        if suffix == ".npz":
            np.savez(fh, **cols)
        else:
            fh.write((",".join(cols) + "\n").encode())
            fmt = ["%.17g" if np.issubdtype(v.dtype, np.floating) else "%d" for v in cols.values()]
            data = (
                np.column_stack([v.astype(float) if v.dtype == bool else v for v in cols.values()])
                if cols
                else np.empty((0, 0))
            )
            np.savetxt(fh, data, fmt=fmt, delimiter=",")
    return path


def read_table(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a table written by :func:`write_table` (``.csv`` or ``.npz``).

    Raises:
        ValueError: if the file cannot be read or has another suffix.
    """
    path = Path(path)
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path) as data:
                return {k: data[k] for k in data.files}
        if path.suffix.lower() == ".csv":
            with open(path) as fh:
                names = fh.readline().strip().split(",")
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
            return {name: data[:, i] for i, name in enumerate(names)}
    except OSError as err:
        raise ValueError(f"table {str(path)!r} cannot be read: {err}") from None
    raise ValueError(f"table {str(path)!r} must end in .csv or .npz")
