"""The design problem: which vehicle fields vary, within which bounds, on which roads, to what end.

A :class:`DesignProblem` is a plain frozen dataclass (hashable, comparable, serialisable to TOML or
JSON) that turns a vehicle into numbers an optimiser or a sweep can use:

- ``problem.vehicle_from_design(x)`` / ``problem.design_from_vehicle(vehicle)``: the design vector
  ``x`` (physical units, shape ``(n_variables,)``, order :attr:`DesignProblem.variable_names`) to a
  :class:`~ride_jax.Vehicle` and back;
- ``problem.objective(vehicle)``: a scalar to minimise;
- ``problem.constraint_values(vehicle)``: ``(n_constraints,)`` normalised constraint values,
  feasible iff every value is <= 0 (``g = value / limit - 1``), names in
  :attr:`DesignProblem.constraint_names`.

All three are pure jnp functions of the vehicle: they jit, ``jax.vmap`` over a batch of vehicles
and differentiate.

Objectives (``objective``):

- ``"comfort"`` (default): ``J = sqrt((a_w,seat^2 + a_w,head^2) / 2)``, ISO 2631-1 Wk weighted
  r.m.s. accelerations in m/s^2, averaged over the scenarios with their weights.
- ``"seat_total_value"``: the seat's ISO 2631-1 total value ``sqrt(a_wx^2 + a_wy^2 + a_wz^2)``
  (x, y Wd-weighted ``seat_acc_x``/``seat_acc_y``, z the Wk seat a_w; comfort multipliers 1, 1,
  1; ``docs/guides/whole-body.md``), averaged over the scenarios with their weights.
- ``"target_band"``: reach a comfort level (``J <= target_aw`` in every scenario, a constraint) and
  within it minimise road holding (``minimise="tyre_load"``: r.m.s. over corners of the dynamic
  tyre-load ratio) or suspension travel (``minimise="susp_travel"``: r.m.s. over corners of the
  r.m.s. suspension deflection, m).

Constraints, per scenario and corner: r.m.s. suspension deflection <= ``max_susp_defl_rms`` (m;
working space / 3), r.m.s. dynamic tyre force / static tyre load <= ``max_tyre_load_ratio``,
optionally the Gaussian lift-off probability <= ``max_lift_off_probability`` and the probability
of exceeding the working space ``susp_travel`` <= ``max_travel_probability``; once per vehicle,
optionally, the frequency named by ``frequency_band_mode`` (a :data:`ride_jax.MODE_LABELS` entry,
default ``"seat"``, or ``"seat_resonance"``, the occupied-seat resonance that Griffin's rule is
about) outside ``frequency_band_hz`` (Griffin's 0.5-4 Hz). Bounds are not constraints:
optimisers keep to them through a bounded transform.

Time domain (``domain="time"``): every scenario is simulated by the nonlinear solver
(:func:`ride_jax.time_metrics`: bump and rebound stops, tyre lift-off, damper tables, semi-active
damping; a linear vehicle by the same solver) over ``duration`` at step ``dt``, statistics from
``t_start``, on any road: a seeded ISO 8608 road (``seed``: the same realisation for every design
and every iteration, common random numbers), an event (``bump:0.06:0.5``), a measured profile
(``profile:FILE``) or an OpenCRG surface (``crg:FILE``, driven at each design's ``half_track``;
in a problem file a relative path is read from the file's folder). The metrics then
carry the same names as the frequency domain's (``seat_aw``, ``susp_defl_rms``,
``tyre_load_ratio`` ...), so ``"comfort"`` and the limits above read the simulation, and add
the event quantities: the objective ``"minimise"`` (or ``"target_band"``) can minimise
``seat_vdv``, ``seat_peak_acc``, ``bump_stop_force`` or ``lift_off``; the limits
``max_bump_stop_force`` (N), ``max_rebound_stop_force`` (N), ``max_lift_off_fraction`` (the
smoothed fraction of time a tyre is off the ground, differentiable), ``max_susp_defl_peak`` (m),
per corner, and ``max_seat_vdv`` (m/s^1.75), ``max_seat_peak_acc`` (m/s^2), per scenario. All are
differentiable through the simulation. A vehicle with nonlinear elements needs the time domain
(the frequency domain would silently ignore them).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._io import read_toml_or_json, to_toml, write_text_atomic
from .._model.assembly import Model, as_model, design_check
from .._model.modes import MODE_LABELS, labelled_frequencies
from .._response.frequency import ride_metrics
from .._response.lift_off import lift_off_probability, travel_exceedance_probability
from .._road.roads import is_random, is_stationary
from .._vehicle.vehicle import (
    FIELD_NAMES,
    Vehicle,
    has_nonlinear,
    paper_vehicle,
    vehicle_from_mapping,
)
from .space import (
    CORNERS,
    Condition,
    DesignVariable,
    Parameter,
    Scenario,
    parameters,
    parse_parameter,
    positive_number,
    road_spec,
    spec_relative_to,
)

__all__ = [
    "DesignVariable",
    "Scenario",
    "Named",
    "Constraint",
    "Limit",
    "DesignProblem",
    "standard_problem",
    "load_problem",
    "save_problem",
]

CORNER_SETS = CORNERS  # historical name


# -- named values ---------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False)
class Named:
    """Values with their names: ``names`` (static, a tuple of str) and ``values`` (k,) array.

    Objective and constraint terms return one, so a name can never drift from its value; the
    names are static PyTree metadata (``jax.eval_shape`` gives them without computing anything).
    """

    names: Sequence[str] = dataclasses.field(metadata={"static": True})
    values: Any

    def __post_init__(self):
        object.__setattr__(self, "names", tuple(self.names))  # static metadata: hashable

    @classmethod
    def concat(cls, parts: Sequence[Named]) -> Named:
        names = tuple(n for p in parts for n in p.names)
        values = [jnp.reshape(p.values, (-1,)) for p in parts]
        return cls(names, jnp.concatenate(values) if values else jnp.zeros((0,)))

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, map(float, np.asarray(self.values)), strict=True))


def comfort_value(metrics: Any) -> jax.Array:
    """``J = sqrt((a_w,seat^2 + a_w,head^2) / 2)``, m/s^2, from :func:`ride_jax.ride_metrics`."""
    return jnp.sqrt(0.5 * (metrics.seat_aw**2 + metrics.head_aw**2))


def _seat_total_value(metrics: Any) -> jax.Array:
    """ISO 2631-1 total value of the seat's three axes, m/s^2 (:class:`WholeBodyMetrics`)."""
    return metrics.seat_total_value


# The objectives that are one scalar of each scenario's metrics, beside MINIMISE's.
_PER_SCENARIO: dict[str, Callable[[Any], jax.Array]] = {
    "comfort": comfort_value,
    "seat_total_value": _seat_total_value,
}


def _rms_over_corners(values: jax.Array) -> jax.Array:
    return jnp.sqrt(jnp.mean(values**2))


# What a target-band problem minimises, by name: a scalar of one scenario's metrics.
MINIMISE: dict[str, Callable[[Any], jax.Array]] = {
    "tyre_load": lambda m: _rms_over_corners(m.tyre_load_ratio),
    "susp_travel": lambda m: _rms_over_corners(m.susp_defl_rms),
    # time domain only (ride_jax.TimeMetrics):
    "seat_vdv": lambda m: m.seat_vdv,
    "seat_peak_acc": lambda m: m.seat_peak_acc,
    "bump_stop_force": lambda m: jnp.max(m.bump_stop_force_peak),
    "lift_off": lambda m: jnp.max(m.lift_off_smooth),
}
# The limited quantity of one scenario's metrics, by constraint name prefix. A quantity of shape
# (4,) gives one constraint per corner (``<prefix>_1`` .. ``_4``), a scalar one.
LIMITED: dict[str, Callable[[Any, Any], jax.Array]] = {
    "susp_defl_rms": lambda m, p: m.susp_defl_rms,
    "tyre_load_ratio": lambda m, p: m.tyre_load_ratio,
    # Gaussian probability that the linear tyre is in tension (ride_jax.lift_off_probability).
    "lift_off_probability": lambda m, p: lift_off_probability(m.tyre_load_ratio),
    # time domain only (ride_jax.TimeMetrics):
    "bump_stop_force": lambda m, p: m.bump_stop_force_peak,
    "rebound_stop_force": lambda m, p: m.rebound_stop_force_peak,
    "lift_off": lambda m, p: m.lift_off_smooth,
    "susp_defl_peak": lambda m, p: m.susp_defl_peak,
    "seat_vdv": lambda m, p: m.seat_vdv,
    "seat_peak_acc": lambda m, p: m.seat_peak_acc,
    # Gaussian probability that |deflection| exceeds the working space (travel_exceedance_...).
    "travel_probability": lambda m, p: travel_exceedance_probability(
        m.susp_defl_rms, p.susp_travel
    ),
    # a target-band problem's comfort level
    "comfort": lambda m, p: comfort_value(m),
}


class Limit(NamedTuple):
    """What a problem attribute limits: ``metric``, a :data:`LIMITED` name, in ``unit``;
    ``kind`` ``"time"`` for a simulated quantity, ``"probability"`` for one in (0, 1)."""

    metric: str
    unit: str
    kind: str = ""


# The per-scenario limits, by the problem attribute (and file key) that holds the limit, in
# constraint order.
LIMITS: dict[str, Limit] = {
    # r.m.s. suspension deflection at every corner (working space / 3)
    "max_susp_defl_rms": Limit("susp_defl_rms", "m"),
    # r.m.s. dynamic tyre force / static tyre load at every corner
    "max_tyre_load_ratio": Limit("tyre_load_ratio", ""),
    # Gaussian probability that a tyre is in tension, Phi(-1 / tyre_load_ratio), at every corner
    "max_lift_off_probability": Limit("lift_off_probability", "", "probability"),
    # peak bump and rebound stop forces at every corner
    "max_bump_stop_force": Limit("bump_stop_force", "N", "time"),
    "max_rebound_stop_force": Limit("rebound_stop_force", "N", "time"),
    # smoothed fraction of time each tyre is off the ground
    "max_lift_off_fraction": Limit("lift_off", "", "time"),
    # peak suspension deflection at every corner
    "max_susp_defl_peak": Limit("susp_defl_peak", "m", "time"),
    # the seat's VDV and peak acceleration, per scenario
    "max_seat_vdv": Limit("seat_vdv", "m/s^1.75", "time"),
    "max_seat_peak_acc": Limit("seat_peak_acc", "m/s^2", "time"),
    # Gaussian probability that |suspension deflection| exceeds susp_travel at every corner
    "max_travel_probability": Limit("travel_probability", "", "probability"),
}
# What the mode-band constraint can target, by name: a frequency (Hz) of one vehicle. The six
# body and occupant mode labels (undamped modes), and the occupied-seat resonance (the peak of the
# floor-to-seat transmissibility, ride_jax.seat_resonance: what Griffin's 0.5-4 Hz rule is about;
# the undamped "seat" mode is the seat pan alone).
FREQUENCY_TARGETS: tuple[str, ...] = (*MODE_LABELS[:6], "seat_resonance")
TIME_ONLY_LIMITS = tuple(attr for attr, limit in LIMITS.items() if limit.kind == "time")
TIME_ONLY_MINIMISE = ("seat_vdv", "seat_peak_acc", "bump_stop_force", "lift_off")
OBJECTIVES = ("comfort", "target_band", "minimise", "seat_total_value")
DOMAINS = ("frequency", "time")
# A problem file's settings beside variables, scenarios and vehicle: file key -> attribute.
SETTINGS: dict[str, str] = {
    "objective": "objective_kind",
    **{k: k for k in ("target_aw", "minimise", "max_susp_defl_rms", "max_tyre_load_ratio")},
    **{k: k for k in ("frequency_band_hz", "frequency_band_mode", "max_lift_off_probability")},
    **{k: k for k in ("max_travel_probability", "susp_travel", "domain", *TIME_ONLY_LIMITS)},
}


class Constraint(NamedTuple):
    """One constraint of a design problem, normalised so that it is feasible iff ``g <= 0``.

    Attributes:
        name: the problem attribute (and file key) that sets it: a :data:`LIMITS` name,
            ``"target_aw"`` or ``"frequency_band_hz"``.
        metric: the constrained quantity, the prefix of the constraint's names: a
            :data:`LIMITED` name, or for ``kind="outside_band"`` a :data:`FREQUENCY_TARGETS` one.
        bound: the limit in the metric's unit, or for ``"outside_band"`` the band ``(low,
            high)``, Hz.
        kind: ``"upper"`` (per scenario: ``g = value / bound - 1``, per corner where the metric
            has four values) or ``"outside_band"`` (once per vehicle: :func:`mode_band_margin`).
    """

    name: str
    metric: str
    bound: float | tuple[float, float]
    kind: str = "upper"

    def named(self, problem: DesignProblem, metrics: Any, suffix: str = "") -> Named:
        """Names and values of an ``"upper"`` constraint on one scenario's metrics."""
        value = LIMITED[self.metric](metrics, problem)
        names = (
            [f"{self.metric}{suffix}"]
            if jnp.ndim(value) == 0
            else [f"{self.metric}_{c}{suffix}" for c in range(1, 5)]
        )
        return Named(names, value / self.bound - 1.0)

    def named_band(self, vehicle: Vehicle | Model) -> Named:
        """Name and value of an ``"outside_band"`` constraint on one vehicle (or its Model)."""
        margin = mode_band_margin(mode_frequency(vehicle, self.metric), self.bound)
        return Named([f"{self.metric}_frequency"], margin)


def _road_name(road) -> str:
    """The road's SPEC where one builds it, else its type (for messages)."""
    try:
        return road_spec(road)
    except ValueError:
        return type(road).__name__


def mode_band_margin(frequency: jax.Array, band: tuple[float, float]) -> jax.Array:
    """Normalised constraint ``g <= 0`` iff ``frequency`` lies outside ``band = (low, high)``.

    The smaller of the two normalised margins ``f / low - 1`` and ``1 - f / high``: negative
    below ``low`` and above ``high``, positive inside.
    """
    lo, hi = band
    return jnp.minimum(frequency / lo - 1.0, 1.0 - frequency / hi)


def _constraint_limit(name: str, value: Any, unit: str) -> float | None:
    if value is None or value is False or value == "off":
        return None
    return positive_number(name, value, unit)


# -- validation (DesignProblem.__post_init__) -----------------------------------------------------


def _tuple_of(items: Sequence[Any], cls: type, name: str, what: str) -> tuple:
    """``items`` as a tuple of ``cls``; ValueError when empty or for another type."""
    items = tuple(items)
    if not items:
        raise ValueError(f"a design problem needs at least one {what}")
    for item in items:
        if not isinstance(item, cls):
            raise ValueError(f"{name} must be ride_jax.{cls.__name__}, got {item!r}")
    return items


def _checked_variables(variables: Sequence[Parameter]) -> tuple[Parameter, ...]:
    variables = _tuple_of(variables, Parameter, "variables", "design variable")
    labels = [v.label for v in variables]
    for i, v in enumerate(variables):
        if labels.index(v.label) != i:
            raise ValueError(f"design variable {v.label!r} appears twice")
        others = {w.corners for w in variables if w.field == v.field and w is not v}
        if others and (v.corners == "all" or "all" in others):
            raise ValueError(
                f"design variable {v.field!r} is given both for all corners and per axle"
            )
    parameters(variables)  # no corner set twice (front and 1, ...)
    return variables


def _checked_scenarios(scenarios: Sequence[Condition], timed: bool) -> tuple[Condition, ...]:
    scenarios = _tuple_of(scenarios, Condition, "scenarios", "scenario")
    for s in scenarios:
        if not timed and not is_stationary(s.road):
            raise ValueError(
                f"scenario {s.label!r}: road {_road_name(s.road)} is a deterministic road, "
                "but the frequency domain (stationary response) needs an ISO 8608 random "
                "road; use the time domain (domain='time'; a problem file's domain = "
                '"time"; ride-jax optimise --domain time)'
            )
    if len({s.label for s in scenarios}) != len(scenarios):
        raise ValueError("scenario labels must be distinct")
    return scenarios


def _check_vehicle(vehicle: Vehicle, variables: Sequence[Parameter], timed: bool) -> None:
    if not isinstance(vehicle, Vehicle) or vehicle.batch_shape:
        raise ValueError("vehicle must be a single Vehicle")
    if not timed and has_nonlinear(vehicle):
        raise ValueError(
            "the vehicle has nonlinear elements (stops, lift-off, damper tables or "
            "semi-active damping), which the frequency domain ignores; use domain='time'"
        )
    for v in variables:
        if getattr(vehicle, v.field) is None:
            raise ValueError(
                f"design variable {v.label!r}: the vehicle has no {v.field} (set it, and "
                "what it needs, on the base vehicle)"
            )


def _check_objective(objective: str, minimise: str, timed: bool) -> None:
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if minimise not in MINIMISE:  # a dict: names of what target_band can minimise
        raise ValueError(f"minimise must be one of {', '.join(MINIMISE)}, got {minimise!r}")
    if not timed and minimise in TIME_ONLY_MINIMISE:
        raise ValueError(f"minimise={minimise!r} needs domain='time'")


def _checked_limit(problem: DesignProblem, attr: str) -> float | None:
    """A :data:`LIMITS` attribute of ``problem``: > 0 or None (off; also False, "off")."""
    _, unit, kind = LIMITS[attr]
    limit = _constraint_limit(attr, getattr(problem, attr), unit)
    if limit is not None and kind == "time" and problem.domain != "time":
        raise ValueError(f"{attr} needs domain='time' (a simulated quantity)")
    if limit is not None and kind == "probability" and not limit < 1.0:
        raise ValueError(f"{attr} must be a probability in (0, 1), got {limit!r}")
    return limit


def _checked_band(band: Any, mode: str) -> tuple[float, float] | None:
    if band is not None and band is not False:
        if len(band) != 2:
            raise ValueError(f"frequency_band_hz must be (low, high), got {band!r}")
        lo = positive_number("frequency_band_hz low", band[0], "Hz")
        hi = positive_number("frequency_band_hz high", band[1], "Hz")
        if not lo < hi:
            raise ValueError(f"frequency_band_hz must have low < high, got ({lo!r}, {hi!r})")
        band = (lo, hi)
    else:
        band = None
    if mode not in FREQUENCY_TARGETS:
        raise ValueError(
            f"frequency_band_mode must be one of {', '.join(FREQUENCY_TARGETS)}, got {mode!r}"
        )
    return band


def _checked(problem: DesignProblem) -> dict[str, Any]:
    """Every attribute of ``problem`` that its constructor normalises, validated."""
    if problem.domain not in DOMAINS:
        raise ValueError(f"domain must be one of {', '.join(DOMAINS)}, got {problem.domain!r}")
    timed = problem.domain == "time"
    variables = _checked_variables(problem.variables)
    scenarios = _checked_scenarios(problem.scenarios, timed)
    _check_vehicle(problem.vehicle, variables, timed)
    _check_objective(problem.objective_kind, problem.minimise, timed)
    return {
        "variables": variables,
        "scenarios": scenarios,
        **{attr: _checked_limit(problem, attr) for attr in LIMITS},
        "target_aw": positive_number("target_aw", problem.target_aw, "m/s^2"),
        "frequency_band_hz": _checked_band(problem.frequency_band_hz, problem.frequency_band_mode),
        "susp_travel": positive_number("susp_travel", problem.susp_travel, "m"),
    }


# -- the design vector ----------------------------------------------------------------------------


class _DesignVector:
    """The design vector of ``self.variables`` over the base vehicle ``self.vehicle``: its names,
    bounds and the maps between vectors and vehicles (the part of :class:`DesignProblem` that a
    sweep or an optimiser's transform needs)."""

    variables: tuple[Parameter, ...]
    vehicle: Vehicle

    @property
    def variable_names(self) -> tuple[str, ...]:
        """Labels of the design variables, in design-vector order."""
        return tuple(v.label for v in self.variables)

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds, (n_variables,), physical units."""
        return np.array([v.lower for v in self.variables])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds, (n_variables,), physical units."""
        return np.array([v.upper for v in self.variables])

    @property
    def log_scale(self) -> np.ndarray:
        """(n_variables,) bool: True where the variable is transformed in log space."""
        return np.array([v.scale == "log" for v in self.variables])

    def vehicle_from_design(self, x: jax.Array) -> Vehicle:
        """The base vehicle with the design variables set from ``x``.

        Arguments:
            x: design vector, (n_variables,), physical units (use ``jax.vmap`` for a batch).

        Returns:
            a :class:`~ride_jax.Vehicle`.
        """
        x = jnp.asarray(x, dtype=jnp.result_type(float))
        if x.shape != (len(self.variables),):
            raise ValueError(
                f"design vector must have shape ({len(self.variables)},) for "
                f"{', '.join(self.variable_names)}, got {x.shape}"
            )
        values: dict[str, jax.Array] = {}
        for i, var in enumerate(self.variables):
            if var.corner_index is not None:
                current = values.get(var.field, jnp.asarray(getattr(self.vehicle, var.field)))
                values[var.field] = current.at[jnp.array(var.corner_index)].set(x[i])
            else:
                values[var.field] = x[i]
        return self.vehicle.replace(**values)

    def design_from_vehicle(self, vehicle: Vehicle) -> jax.Array:
        """The design vector of ``vehicle`` (mean over the variable's corners), (n_variables,)."""
        out = []
        for var in self.variables:
            value = jnp.asarray(getattr(vehicle, var.field))
            if var.corner_index is not None:
                value = jnp.mean(value[..., jnp.array(var.corner_index)], axis=-1)
            out.append(value)
        return jnp.stack(out, axis=-1)

    def initial_design(self) -> np.ndarray:
        """The base vehicle's design vector, clipped into the bounds, (n_variables,)."""
        x = np.asarray(self.design_from_vehicle(self.vehicle), dtype=float)
        return np.clip(x, self.lower, self.upper)

    def check_design(self, x: Any, *, name: str = "design") -> np.ndarray:
        """Validate a concrete design vector against shape and bounds; return it as floats.

        Raises:
            ValueError: naming the variable, its value and its bounds.
        """
        arr = np.asarray(x, dtype=float)
        if arr.shape != (len(self.variables),):
            raise ValueError(
                f"{name} must have {len(self.variables)} values "
                f"({', '.join(self.variable_names)}), got shape {arr.shape}"
            )
        for var, value in zip(self.variables, arr, strict=True):
            if not (np.isfinite(value) and var.lower <= value <= var.upper):
                raise ValueError(
                    f"{name}: {var.label} must be in [{var.lower:g}, {var.upper:g}] {var.unit}, "
                    f"got {value!r}"
                )
        return arr


def _time_metrics(problem: DesignProblem, vehicle: Vehicle) -> tuple[Any, ...]:
    """:meth:`DesignProblem.scenario_metrics` in the time domain."""
    from .._response.nonlinear import time_metrics
    from .._road.roads import for_vehicle

    out = []
    for s in problem.scenarios:
        road = s.road
        if is_random(road):  # isotropic tracks: the base vehicle's, so that
            road = for_vehicle(road, problem.vehicle)  # every design drives one realisation
        # (a CRG road's tyres follow each design's own half_track, in time_metrics)
        key = jax.random.key(s.seed) if is_random(road) else None
        out.append(
            time_metrics(
                vehicle,
                road,
                speed=s.speed,
                duration=s.duration,
                dt=s.dt,
                key=key,
                t_start=s.t_start,
            )
        )
    return tuple(out)


# -- files ----------------------------------------------------------------------------------------


def _problem_to_dict(problem: DesignProblem) -> dict[str, Any]:
    def off(value):  # a constraint switched off is written false
        return False if value is None else value

    band = problem.frequency_band_hz
    return {
        "objective": problem.objective_kind,
        "target_aw": problem.target_aw,
        "minimise": problem.minimise,
        "max_susp_defl_rms": off(problem.max_susp_defl_rms),
        "max_tyre_load_ratio": off(problem.max_tyre_load_ratio),
        "frequency_band_hz": False if band is None else list(band),
        "frequency_band_mode": problem.frequency_band_mode,
        "max_lift_off_probability": off(problem.max_lift_off_probability),
        "max_travel_probability": off(problem.max_travel_probability),
        "susp_travel": problem.susp_travel,
        # Time-domain settings only where used: files of frequency problems stay as they were.
        **({"domain": problem.domain} if problem.domain != "frequency" else {}),
        **{a: getattr(problem, a) for a in TIME_ONLY_LIMITS if getattr(problem, a) is not None},
        "variables": [v.to_dict() for v in problem.variables],
        "scenarios": [s.to_dict() for s in problem.scenarios],
        "vehicle": problem.vehicle.to_dict(),
    }


def _problem_from_dict(cls, data: Mapping[str, Any], source: str, folder: str | None):
    if not isinstance(data, Mapping):
        raise ValueError(f"{source} must hold a table of problem settings")
    known = {*SETTINGS, "variables", "scenarios", "vehicle"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(
            f"unknown problem key {unknown[0]!r} in {source}; valid: {', '.join(sorted(known))}"
        )
    try:
        raw_vars = data.get("variables")
        if not isinstance(raw_vars, list) or not raw_vars:
            raise ValueError("variables must be a non-empty list of tables")
        variables = tuple(Parameter.from_dict(v) for v in raw_vars)
        raw_scen = data.get("scenarios", [{}])
        if not isinstance(raw_scen, list):
            raise ValueError("scenarios must be a list of tables")
        scenarios = tuple(Condition.from_dict(s, folder=folder) for s in raw_scen)
        vehicle = vehicle_from_mapping(data.get("vehicle", {}), source=f"{source} [vehicle]")
        kwargs = {attr: data[key] for key, attr in SETTINGS.items() if key in data}
        if "frequency_band_hz" in data:
            band = data["frequency_band_hz"]
            kwargs["frequency_band_hz"] = None if band in (None, False) else tuple(band)
        return cls(variables=variables, scenarios=scenarios, vehicle=vehicle, **kwargs)
    except (ValueError, TypeError) as err:
        raise ValueError(f"{err} (in {source})") from None


@dataclasses.dataclass(frozen=True, eq=False)
class DesignProblem(_DesignVector):
    """A ride design problem (see the module docstring for objectives and constraints).

    Attributes:
        variables: the design variables (tuple of :class:`~ride_jax.Parameter`; ``DesignVariable``
            is an alias), in design-vector order.
        scenarios: one or more :class:`~ride_jax.Condition` (tuple; ``Scenario`` builds one),
            averaged with their weights: ISO 8608 roads in the frequency domain, any road in the
            time domain.
        vehicle: the base vehicle; fields that are not design variables keep its values.
        objective: ``"comfort"``, ``"target_band"`` or ``"minimise"`` (minimise ``minimise``
            under the limits alone).
        target_aw: comfort limit for ``"target_band"``, m/s^2 (0.63: upper edge of "a little
            uncomfortable", ISO 2631-1 Annex C).
        minimise: what ``"target_band"`` and ``"minimise"`` minimise: a :data:`MINIMISE` name
            (``"tyre_load"``, ``"susp_travel"``; time domain also ``"seat_vdv"``,
            ``"seat_peak_acc"``, ``"bump_stop_force"``, ``"lift_off"``).
        frequency_band_hz: ``(low, high)`` band, Hz, the mode ``frequency_band_mode`` must avoid,
            or None (off).
        frequency_band_mode: what that constraint targets: a mode label (``ride_jax.MODE_LABELS``,
            undamped modes) or ``"seat_resonance"`` (the occupied-seat resonance, the peak of the
            floor-to-seat transmissibility; :data:`FREQUENCY_TARGETS`).
        susp_travel: suspension working space each way from static, m (default 0.06).
        domain: ``"frequency"`` (stationary response of the linear model on ISO 8608 roads) or
            ``"time"`` (the nonlinear simulation on each scenario; module docstring).
        max_*: upper limits on the quantities of :data:`LIMITS` (per corner where they have
            four values), in its units, or None (off): ``max_susp_defl_rms`` (default 0.020 m),
            ``max_tyre_load_ratio`` (default 1/3), ``max_lift_off_probability``,
            ``max_travel_probability``, and in the time domain ``max_bump_stop_force``,
            ``max_rebound_stop_force``, ``max_lift_off_fraction``, ``max_susp_defl_peak``,
            ``max_seat_vdv``, ``max_seat_peak_acc``. Those set are the :class:`Constraint`
            objects of :attr:`constraints`.

    Raises:
        ValueError: for an empty or duplicate variable list, no scenario, an unknown objective,
            a limit <= 0, or a band with low >= high.
    """

    variables: tuple[Parameter, ...]
    scenarios: tuple[Condition, ...] = (Scenario(),)
    vehicle: Vehicle = dataclasses.field(default_factory=paper_vehicle)
    objective_kind: str = "comfort"
    target_aw: float = 0.63
    minimise: str = "tyre_load"
    max_susp_defl_rms: float | None = 0.020
    max_tyre_load_ratio: float | None = 1.0 / 3.0
    frequency_band_hz: tuple[float, float] | None = None
    frequency_band_mode: str = "seat"
    max_lift_off_probability: float | None = None
    max_travel_probability: float | None = None
    susp_travel: float = 0.06
    domain: str = "frequency"
    max_bump_stop_force: float | None = None
    max_rebound_stop_force: float | None = None
    max_lift_off_fraction: float | None = None
    max_susp_defl_peak: float | None = None
    max_seat_vdv: float | None = None
    max_seat_peak_acc: float | None = None

    def __post_init__(self):
        for attr, value in _checked(self).items():
            object.__setattr__(self, attr, value)

    # -- identity ---------------------------------------------------------------------------------

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DesignProblem):
            return NotImplemented
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash((type(self).__name__, json.dumps(self.to_dict(), sort_keys=True)))

    def replace(self, **changes: Any) -> DesignProblem:
        """A copy with some attributes changed (validated like the constructor)."""
        return dataclasses.replace(self, **changes)

    # -- objective and constraints ----------------------------------------------------------------

    @property
    def frequency_metrics(self) -> Callable[..., Any]:
        """The function a frequency-domain scenario's metrics come from:
        :func:`ride_jax.ride_metrics`, or :func:`ride_jax.whole_body_metrics` for the
        ``"seat_total_value"`` objective (the seat's x and y axes too)."""
        if self.objective_kind == "seat_total_value":
            from .._response.whole_body import whole_body_metrics

            return whole_body_metrics
        return ride_metrics

    def scenario_metrics(
        self, vehicle: Vehicle | Model, *, solver: str = "sparse", known: Mapping | None = None
    ) -> tuple[Any, ...]:
        """Metrics of ``vehicle`` (in the frequency domain, or its :class:`~ride_jax.Model`) in
        every scenario (a tuple): :attr:`frequency_metrics`, or in the time domain
        :func:`ride_jax.time_metrics` (each scenario's road realisation fixed by its ``seed``:
        common random numbers across designs and iterations).

        ``solver``: the frequency domain's linear solve (:func:`ride_jax.ride_metrics`; static),
        unused in the time domain. ``known``: scenario index -> its metrics, already computed
        (a sweep on that scenario's own road and speed: ``ride_jax.evaluate``); frequency domain
        only."""
        known = {} if known is None else known
        if self.domain == "frequency":
            metrics = self.frequency_metrics
            return tuple(
                known[i] if i in known else metrics(vehicle, s.road, speed=s.speed, solver=solver)
                for i, s in enumerate(self.scenarios)
            )
        if known:
            raise ValueError("known scenario metrics are for the frequency domain only")
        return _time_metrics(self, vehicle)

    @property
    def weights(self) -> np.ndarray:
        """Scenario weights normalised to sum 1, (n_scenarios,)."""
        w = np.array([s.weight for s in self.scenarios])
        return w / np.sum(w)

    def objective_term(self, metrics: Sequence[Any]) -> jax.Array:
        """The scalar objective from :meth:`scenario_metrics`: the weighted mean over scenarios
        of J (``"comfort"``) or of :data:`MINIMISE` ``[minimise]`` (``"target_band"``)."""
        # (issue 16: "seat_total_value", the seat's three-axis total value)
        per = _PER_SCENARIO.get(self.objective_kind, MINIMISE[self.minimise])
        return jnp.sum(jnp.asarray(self.weights) * jnp.stack([per(m) for m in metrics]))

    @functools.cached_property
    def constraints(self) -> tuple[Constraint, ...]:
        """The constraints that are set, in order: every :data:`LIMITS` limit that is not None,
        ``comfort`` (``J <= target_aw``) for ``"target_band"``, then the mode band."""
        out = [Constraint(a, LIMITS[a].metric, getattr(self, a)) for a in LIMITS]
        if self.objective_kind == "target_band":
            out.append(Constraint("target_aw", "comfort", self.target_aw))
        band = ("frequency_band_hz", self.frequency_band_mode, self.frequency_band_hz)
        out.append(Constraint(*band, kind="outside_band"))
        return tuple(c for c in out if c.bound is not None)

    def named_constraints(self, vehicle: Vehicle | Model, metrics: Sequence[Any]) -> Named:
        """Every normalised constraint (feasible iff <= 0) with its name, in order.

        Per scenario (suffix ``@label`` when there are several): each ``"upper"``
        :attr:`constraints` entry, ``<quantity>_<corner> = value / limit - 1`` for corners 1-4
        (``comfort = J / target_aw - 1`` for ``"target_band"``). Once per vehicle, with
        ``frequency_band_hz``: ``<mode>_frequency`` (:func:`mode_band_margin`).
        """
        several = len(self.scenarios) > 1
        parts = [
            c.named(self, m, f"@{s.label}" if several else "")
            for s, m in zip(self.scenarios, metrics, strict=True)
            for c in self.constraints
            if c.kind == "upper"
        ]
        parts += [c.named_band(vehicle) for c in self.constraints if c.kind == "outside_band"]
        return Named.concat(parts)

    @functools.cached_property
    def constraint_names(self) -> tuple[str, ...]:
        """Names of the entries of :meth:`constraint_values`, in order (from
        :meth:`named_constraints`, traced abstractly: nothing is computed). The trace takes the
        dense solve: the names do not depend on the solver, and the sparse one traced 0.3 s
        longer (BENCHMARKS.md). :meth:`constraint_names_of` skips the model's trace."""
        metrics = jax.eval_shape(lambda: self.scenario_metrics(self.vehicle, solver="dense"))
        return self.constraint_names_of(metrics)

    def constraint_names_of(self, metrics: Sequence[Any]) -> tuple[str, ...]:
        """:attr:`constraint_names` from :meth:`scenario_metrics` output already computed (their
        shapes only: arrays or ``jax.ShapeDtypeStruct``), tracing :meth:`named_constraints`
        alone (what :func:`ride_jax.optimise` does with its own metrics: the model's abstract
        trace took 0.21 s of a warm ``ride-jax optimise``)."""
        shapes = jax.tree.map(lambda a: jax.ShapeDtypeStruct(np.shape(a), a.dtype), metrics)
        return jax.eval_shape(lambda m: self.named_constraints(self.vehicle, m), shapes).names

    def evaluate(self, vehicle: Vehicle, *, solver: str = "sparse") -> tuple[jax.Array, jax.Array]:
        """Objective and constraint values from one evaluation of the metrics (``solver`` as
        :meth:`scenario_metrics`): ``(objective (), constraints (n_constraints,))``, as
        :meth:`objective` and :meth:`constraint_values`."""
        return self.evaluate_with_metrics(vehicle, solver=solver)[:2]

    def evaluate_with_metrics(
        self, vehicle: Vehicle, *, solver: str = "sparse", known: Mapping | None = None
    ) -> tuple:
        """:meth:`evaluate` and the :meth:`scenario_metrics` it came from, ``(objective,
        constraints, metrics)``: what the optimiser evaluates at each design. ``known`` as
        :meth:`scenario_metrics` (a sweep's own solve of a scenario, ``ride_jax.evaluate``).

        In the frequency domain the model is assembled once, here, and shared by every
        scenario's metrics, the constraints and the design check (a traced program then holds
        one assembly instead of one per use: the optimiser's program of the standard problem
        traces and compiles 1.3-2.0 s faster, BENCHMARKS.md).
        """
        if self.domain == "frequency":
            vehicle = as_model(vehicle)
        # ``known`` only when given: a subclass's scenario_metrics may not take it.
        given = {} if known is None else {"known": known}
        metrics = self.scenario_metrics(vehicle, solver=solver, **given)
        return (*self.evaluate_metrics(vehicle, metrics), metrics)

    def evaluate_metrics(self, vehicle: Vehicle | Model, metrics: Sequence[Any]) -> tuple:
        """:meth:`evaluate` from already computed :meth:`scenario_metrics` of ``vehicle`` (or,
        in the frequency domain, its :class:`~ride_jax.Model`)."""
        g = self.named_constraints(vehicle, metrics).values
        # A physically impossible design (negative static tyre load, a 0 Hz mechanism) is never
        # feasible, whatever its metrics say: NaN constraints (ride_jax._model.assembly.
        # design_check). Only its boolean is used: no derivative through it (smaller jacfwd).
        g = jnp.where(design_check(jax.lax.stop_gradient(vehicle)).ok, g, jnp.nan)
        return self.objective_term(metrics), g

    def objective(self, vehicle: Vehicle) -> jax.Array:
        """The scalar objective of ``vehicle`` (m/s^2 for ``"comfort"``); jit-able, vmappable."""
        return self.evaluate(vehicle)[0]

    def constraint_values(self, vehicle: Vehicle) -> jax.Array:
        """Normalised constraints, (n_constraints,), feasible iff all <= 0; jit-able, vmappable."""
        return self.evaluate(vehicle)[1]

    def fingerprint(self) -> dict[str, Any] | None:
        """Plain data that determines every program traced from this problem, or None.

        A frequency-domain problem is plain data (ISO 8608 roads): its :meth:`to_dict`. A
        time-domain one may read road files whose contents its dict does not hold: None. So is
        a subclass's (its methods may compute anything, and its dict is its parent's). The
        key of a program kept traced on disk (``ride_jax._app.cache.exported_call``).
        """
        plain = type(self) is DesignProblem and self.domain == "frequency"
        return self.to_dict() if plain else None

    # -- files ------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain data (str, float, bool, lists, dicts) that :meth:`from_dict` reads back."""
        return _problem_to_dict(self)

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, source: str = "problem", folder: str | None = None
    ) -> DesignProblem:
        """Build a problem from :meth:`to_dict` data; missing keys take the defaults.

        A constraint is switched off with ``false`` (or JSON ``null``). ``vehicle`` holds vehicle
        fields (missing ones take the paper's values). A scenario's ``road = "crg:FILE"`` or
        ``"profile:FILE"`` with a relative ``FILE`` is read from ``folder`` (the problem file's
        folder) when given, else from the working directory.

        Raises:
            ValueError: naming ``source`` for an unknown key or an invalid value.
        """
        return _problem_from_dict(cls, data, source, folder)


def mode_frequency(vehicle: Vehicle | Model, label: str) -> jax.Array:
    """Undamped natural frequency, Hz, of the mode labelled ``label`` (``ride_jax.MODE_LABELS``),
    from :func:`ride_jax._model.modes.labelled_frequencies`; differentiable for distinct
    frequencies.
    ``"seat_resonance"`` gives the occupied-seat resonance (:func:`ride_jax.seat_resonance`)."""
    if label == "seat_resonance":
        from .._response.seat import resonance_jit

        return resonance_jit(vehicle)[0]
    return labelled_frequencies(vehicle)[MODE_LABELS.index(label)]


def standard_problem() -> DesignProblem:
    """The standard problem of the Optimiser issue.

    ISO 8608 class C geometric mean (G_d(n0) = 256e-6 m^3, w = 2, 0.01-10 cycles/m), 80 km/h,
    identical tracks; the paper's vehicle; ``k_susp`` in [10 000, 60 000] N/m and ``c_susp`` in
    [200, 6000] N s/m at all four corners, ``k_seat`` in [10 000, 100 000] N/m, ``c_seat`` in
    [50, 2000] N s/m; minimise J subject to r.m.s. suspension deflection <= 20 mm and r.m.s.
    dynamic tyre force <= static tyre load / 3 at every corner.
    """
    return DesignProblem(
        variables=(
            DesignVariable("k_susp", 10_000.0, 60_000.0),
            DesignVariable("c_susp", 200.0, 6000.0),
            DesignVariable("k_seat", 10_000.0, 100_000.0),
            DesignVariable("c_seat", 50.0, 2000.0),
        ),
        scenarios=(Condition.from_spec("iso8608:C", 80.0),),
    )


def problem_with(
    problem: DesignProblem,
    *,
    vary: Sequence[str | Parameter] | None = None,
    road: str | None = None,
    road_class: str | None = None,
    speed_kmh: float | None = None,
    tracks: str | None = None,
) -> DesignProblem:
    """``problem`` with other design variables and/or a single other scenario (CLI helper).

    Arguments:
        vary: parameters, each a :class:`~ride_jax.Parameter`, a full ``NAME=LO:HI[:log]``
            spelling (as ``sweep --vary``), or a bare ``NAME`` (``k_susp``, ``k_susp_front``,
            ``k_susp_1``): a bare name already in the problem keeps its bounds, one whose field is
            in the problem takes that field's bounds, a new one gets [0.5, 2] x its base value.
        road: a road spec for the single scenario: ``iso8608:CLASS`` (A-H); a time-domain
            problem takes any spec (``iso8608:CLASS:SEED``, ``bump:...``, ``crg:FILE``,
            ``profile:FILE``) and keeps the first scenario's ``duration``, ``dt``, ``t_start``
            (and ``seed``, unless the spec gives one).
        road_class: the same as ``road="iso8608:<class>"`` (historical).
        speed_kmh: its speed, km/h; tracks: its left/right tracks.

    Raises:
        ValueError: for an unknown parameter, or a road that is not ISO 8608 in a frequency-domain
            problem.
    """
    if vary is not None:
        existing = {v.label: v for v in problem.variables}
        by_field = {v.field: v for v in problem.variables}
        variables = []
        for item in vary:
            if isinstance(item, Parameter):
                variables.append(item)
                continue
            item = item.strip()
            if "=" in item:
                variables.append(parse_parameter(item, default_scale=""))
                continue
            try:
                field = Parameter(item, 1.0, 2.0).field
            except ValueError:
                raise ValueError(
                    f"--vary: {item!r} is not a vehicle field; valid fields: "
                    f"{', '.join(FIELD_NAMES)} (per-corner ones with _front, _rear, _1.._4)"
                ) from None
            if item in existing:
                variables.append(existing[item])
            elif field in by_field:
                v = by_field[field]
                variables.append(Parameter(item, v.lower, v.upper, v.scale))
            else:
                base = float(np.mean(np.asarray(getattr(problem.vehicle, field))))
                lo, hi = (0.5 * base, 2.0 * base) if base > 0 else (base - 0.1, base + 0.1)
                variables.append(Parameter(item, lo, hi))
        problem = problem.replace(variables=tuple(variables))
    if road_class is not None and road is None:
        road = f"iso8608:{road_class}"
    if road is not None or speed_kmh is not None or tracks is not None:
        first = problem.scenarios[0]
        speed = first.speed_kmh if speed_kmh is None else speed_kmh
        tracks = first.tracks if tracks is None else tracks
        if road is None:
            scen = first.replace(speed_kmh=speed, tracks=tracks, weight=1.0)
        elif problem.domain == "time":
            timed = {k: getattr(first, k) for k in ("duration", "dt", "t_start", "seed")}
            if road.startswith("iso8608:") and road.count(":") == 2:
                del timed["seed"]  # the spec's own
            scen = Condition.from_spec(road, speed, tracks=tracks or "identical", **timed)
        else:
            kind = road.partition(":")[0].lower()
            if kind != "iso8608" or road.count(":") != 1:
                raise ValueError(
                    f"road {road!r}: a frequency-domain design problem takes iso8608:CLASS (A-H); "
                    "other roads (events, crg:FILE, profile:FILE) need the time domain"
                )
            scen = Condition.from_spec(road, speed, tracks=tracks)
        problem = problem.replace(scenarios=(scen,))
    return problem


# -- files ---------------------------------------------------------------------------------------

_TOML_HEADER = "# ride_jax design problem (SI units; see ride_jax/_problem.py)"


def save_problem(problem: DesignProblem, path: str | os.PathLike) -> None:
    """Write ``problem`` to a ``.toml`` or ``.json`` file (atomically); it loads back equal.

    A scenario's ``crg:FILE`` or ``profile:FILE`` road is written with ``FILE`` relative to the
    problem file's folder (the folder :func:`load_problem` reads it from).

    Raises:
        ValueError: for another file suffix.
    """
    path = Path(path)
    data = problem.to_dict()
    for scenario in data["scenarios"]:
        if "road" in scenario:
            scenario["road"] = spec_relative_to(scenario["road"], path.parent)
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = json.dumps(data, indent=2) + "\n"
    elif suffix == ".toml":
        text = to_toml(data, header=_TOML_HEADER)
    else:
        raise ValueError(f"problem file {str(path)!r} must end in .toml or .json")
    write_text_atomic(path, text)


def load_problem(path: str | os.PathLike) -> DesignProblem:
    """Read a problem written by :func:`save_problem` (or by hand) from ``.toml`` or ``.json``;
    relative ``crg:FILE`` / ``profile:FILE`` roads are read from the problem file's folder.

    Raises:
        ValueError: if the file is missing, does not parse or holds an invalid problem.
    """
    path = Path(path)
    data = read_toml_or_json(path, what="problem file")
    return DesignProblem.from_dict(data, source=str(path), folder=str(path.parent))
