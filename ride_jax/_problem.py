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
- ``"target_band"``: reach a comfort level (``J <= target_aw`` in every scenario, a constraint) and
  within it minimise road holding (``minimise="tyre_load"``: r.m.s. over corners of the dynamic
  tyre-load ratio) or suspension travel (``minimise="susp_travel"``: r.m.s. over corners of the
  r.m.s. suspension deflection, m).

Constraints, per scenario and corner: r.m.s. suspension deflection <= ``max_susp_defl_rms`` (m;
working space / 3), r.m.s. dynamic tyre force / static tyre load <= ``max_tyre_load_ratio``; once
per vehicle, optionally, the natural frequency of the mode labelled ``frequency_band_mode`` (a
:data:`ride_jax.MODE_LABELS` entry, default ``"seat"``) outside ``frequency_band_hz`` (Griffin's
0.5-4 Hz). Bounds are not constraints: optimisers keep to them through a bounded transform.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ._io import read_toml_or_json, write_text_atomic
from ._modes import MODE_LABELS, _greedy_assign, _undamped
from ._road import ISO8608_CLASSES, TRACKS, ISO8608Road
from ._vehicle import (
    _FIELDS,
    FIELD_NAMES,
    PER_CORNER,
    Vehicle,
    _check_value,
    paper_vehicle,
    vehicle_from_mapping,
)

__all__ = [
    "DesignVariable",
    "Scenario",
    "DesignProblem",
    "standard_problem",
    "load_problem",
    "save_problem",
]

CORNER_SETS: dict[str, tuple[int, ...]] = {"all": (0, 1, 2, 3), "front": (0, 1), "rear": (2, 3)}
OBJECTIVES = ("comfort", "target_band")
MINIMISE = ("tyre_load", "susp_travel")
SCALES = ("log", "linear")


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value: Any, unit: str) -> float:
    value = _finite(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be > 0 {unit}, got {value!r}".replace("  ", " "))
    return value


@dataclasses.dataclass(frozen=True)
class DesignVariable:
    """One design variable: a vehicle field (or some corners of a per-corner field) and bounds.

    Attributes:
        name: a vehicle field (:data:`ride_jax.FIELD_NAMES`).
        lower, upper: bounds in the field's unit (``lower < upper``, both valid field values).
        corners: for a per-corner field, ``"all"`` (one value for the four corners), ``"front"``
            (corners 1-2) or ``"rear"`` (corners 3-4); ``"all"`` for other fields.
        scale: ``"log"`` (bounded transform in log space; needs ``lower > 0``, the default when
            it is) or ``"linear"``.

    Raises:
        ValueError: for an unknown field, bounds with ``lower >= upper`` or outside the field's
            valid range, an unknown ``corners`` or ``scale``.
    """

    name: str
    lower: float
    upper: float
    corners: str = "all"
    scale: str = ""

    def __post_init__(self):
        if self.name not in FIELD_NAMES:
            raise ValueError(
                f"design variable {self.name!r} is not a vehicle field; valid fields: "
                f"{', '.join(FIELD_NAMES)}"
            )
        unit = _FIELDS[self.name][0]
        lower = _finite(f"lower bound of {self.name}", self.lower)
        upper = _finite(f"upper bound of {self.name}", self.upper)
        if not lower < upper:
            raise ValueError(
                f"bounds of {self.name} must have lower < upper, got lower={lower!r}, "
                f"upper={upper!r} {unit}"
            )
        for value in (lower, upper):
            _check_value(self.name, value)
        if self.corners not in CORNER_SETS:
            raise ValueError(
                f"corners of {self.name} must be one of {', '.join(CORNER_SETS)}, "
                f"got {self.corners!r}"
            )
        if self.corners != "all" and self.name not in PER_CORNER:
            raise ValueError(
                f"corners={self.corners!r} needs a per-corner field "
                f"({', '.join(sorted(PER_CORNER))}), got {self.name!r}"
            )
        scale = self.scale or ("log" if lower > 0 else "linear")
        if scale not in SCALES:
            raise ValueError(f"scale of {self.name} must be log or linear, got {self.scale!r}")
        if scale == "log" and not lower > 0:
            raise ValueError(
                f"scale='log' for {self.name} needs lower > 0, got lower={lower!r} {unit}"
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "scale", scale)

    @property
    def label(self) -> str:
        """``name``, or ``name_front`` / ``name_rear`` for a front or rear variable."""
        return self.name if self.corners == "all" else f"{self.name}_{self.corners}"

    @property
    def unit(self) -> str:
        return _FIELDS[self.name][0]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One operating condition: a stationary ISO 8608 road at a speed, with a weight.

    Attributes:
        gd_n0: G_d(n0) at n0 = 0.1 cycles/m, m^3 (class C geometric mean 256e-6).
        speed_kmh: forward speed, km/h.
        weight: weight in the objective average (> 0).
        waviness: ISO 8608 exponent w.
        n_min, n_max: spatial band, cycles/m.
        tracks: ``"identical"``, ``"independent"`` or ``"coherent"`` left/right tracks.
        n_coherence: cycles/m, for ``tracks="coherent"``.
        label: short name used in constraint names; default from the class and speed.
    """

    gd_n0: float = ISO8608_CLASSES["C"]
    speed_kmh: float = 80.0
    weight: float = 1.0
    waviness: float = 2.0
    n_min: float = 0.01
    n_max: float = 10.0
    tracks: str = "identical"
    n_coherence: float = 0.2
    label: str = ""

    def __post_init__(self):
        for name, unit in (
            ("gd_n0", "m^3"),
            ("speed_kmh", "km/h"),
            ("weight", ""),
            ("waviness", ""),
            ("n_min", "cycles/m"),
            ("n_max", "cycles/m"),
            ("n_coherence", "cycles/m"),
        ):
            object.__setattr__(self, name, _positive(f"scenario {name}", getattr(self, name), unit))
        if not self.n_min < self.n_max:
            raise ValueError(
                f"scenario n_min must be < n_max, got {self.n_min!r} and {self.n_max!r} cycles/m"
            )
        if self.tracks not in TRACKS:
            raise ValueError(
                f"scenario tracks must be one of {', '.join(TRACKS)}, got {self.tracks!r}"
            )
        if not self.label:
            cls = next((c for c, g in ISO8608_CLASSES.items() if g == self.gd_n0), None)
            road = f"class {cls}" if cls else f"Gd {self.gd_n0:.3g}"
            object.__setattr__(self, "label", f"{road} {self.speed_kmh:g} km/h")

    @classmethod
    def from_class(cls, road_class: str = "C", speed_kmh: float = 80.0, **kwargs) -> Scenario:
        """A scenario on the geometric-mean road of an ISO 8608 class ``"A"`` .. ``"H"``."""
        key = str(road_class).upper()
        if key not in ISO8608_CLASSES:
            raise ValueError(f"unknown ISO 8608 road class {road_class!r}; valid: A-H")
        return cls(gd_n0=ISO8608_CLASSES[key], speed_kmh=speed_kmh, **kwargs)

    @property
    def speed(self) -> float:
        """Forward speed, m/s."""
        return self.speed_kmh / 3.6

    def road(self) -> ISO8608Road:
        return ISO8608Road(
            gd_n0=self.gd_n0,
            waviness=self.waviness,
            n_min=self.n_min,
            n_max=self.n_max,
            n_coherence=self.n_coherence,
            tracks=self.tracks,
        )


def _constraint_limit(name: str, value: Any, unit: str) -> float | None:
    if value is None or value is False or value == "off":
        return None
    return _positive(name, value, unit)


@dataclasses.dataclass(frozen=True, eq=False)
class DesignProblem:
    """A ride design problem (see the module docstring for objectives and constraints).

    Attributes:
        variables: the design variables (tuple of :class:`DesignVariable`), in design-vector order.
        scenarios: one or more :class:`Scenario` (tuple).
        vehicle: the base vehicle; fields that are not design variables keep its values.
        objective: ``"comfort"`` or ``"target_band"``.
        target_aw: comfort limit for ``"target_band"``, m/s^2 (0.63: upper edge of "a little
            uncomfortable", ISO 2631-1 Annex C).
        minimise: what ``"target_band"`` minimises: ``"tyre_load"`` or ``"susp_travel"``.
        max_susp_defl_rms: limit on r.m.s. suspension deflection at every corner, m, or None.
        max_tyre_load_ratio: limit on r.m.s. dynamic tyre force / static tyre load, or None.
        frequency_band_hz: ``(low, high)`` band, Hz, the mode ``frequency_band_mode`` must avoid,
            or None (off).
        frequency_band_mode: the mode label (``ride_jax.MODE_LABELS``) for that constraint.

    Raises:
        ValueError: for an empty or duplicate variable list, no scenario, an unknown objective,
            a limit <= 0, or a band with low >= high.
    """

    variables: tuple[DesignVariable, ...]
    scenarios: tuple[Scenario, ...] = (Scenario(),)
    vehicle: Vehicle = dataclasses.field(default_factory=paper_vehicle)
    objective_kind: str = "comfort"
    target_aw: float = 0.63
    minimise: str = "tyre_load"
    max_susp_defl_rms: float | None = 0.020
    max_tyre_load_ratio: float | None = 1.0 / 3.0
    frequency_band_hz: tuple[float, float] | None = None
    frequency_band_mode: str = "seat"

    def __post_init__(self):
        variables = tuple(self.variables)
        if not variables:
            raise ValueError("a design problem needs at least one design variable")
        for v in variables:
            if not isinstance(v, DesignVariable):
                raise ValueError(f"variables must be DesignVariable, got {v!r}")
        labels = [v.label for v in variables]
        for i, v in enumerate(variables):
            if labels.index(v.label) != i:
                raise ValueError(f"design variable {v.label!r} appears twice")
            others = {w.corners for w in variables if w.name == v.name and w is not v}
            if others and (v.corners == "all" or "all" in others):
                raise ValueError(
                    f"design variable {v.name!r} is given both for all corners and per axle"
                )
        scenarios = tuple(self.scenarios)
        if not scenarios:
            raise ValueError("a design problem needs at least one scenario")
        if len({s.label for s in scenarios}) != len(scenarios):
            raise ValueError("scenario labels must be distinct")
        if not isinstance(self.vehicle, Vehicle) or self.vehicle.batch_shape:
            raise ValueError("vehicle must be a single Vehicle")
        if self.objective_kind not in OBJECTIVES:
            raise ValueError(
                f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective_kind!r}"
            )
        if self.minimise not in MINIMISE:
            raise ValueError(
                f"minimise must be one of {', '.join(MINIMISE)}, got {self.minimise!r}"
            )
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "scenarios", scenarios)
        object.__setattr__(self, "target_aw", _positive("target_aw", self.target_aw, "m/s^2"))
        object.__setattr__(
            self,
            "max_susp_defl_rms",
            _constraint_limit("max_susp_defl_rms", self.max_susp_defl_rms, "m"),
        )
        object.__setattr__(
            self,
            "max_tyre_load_ratio",
            _constraint_limit("max_tyre_load_ratio", self.max_tyre_load_ratio, ""),
        )
        band = self.frequency_band_hz
        if band is not None and band is not False:
            if len(band) != 2:
                raise ValueError(f"frequency_band_hz must be (low, high), got {band!r}")
            lo = _positive("frequency_band_hz low", band[0], "Hz")
            hi = _positive("frequency_band_hz high", band[1], "Hz")
            if not lo < hi:
                raise ValueError(f"frequency_band_hz must have low < high, got ({lo!r}, {hi!r})")
            band = (lo, hi)
        else:
            band = None
        object.__setattr__(self, "frequency_band_hz", band)
        if self.frequency_band_mode not in MODE_LABELS[:6]:
            raise ValueError(
                f"frequency_band_mode must be one of {', '.join(MODE_LABELS[:6])}, "
                f"got {self.frequency_band_mode!r}"
            )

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

    # -- design vector ----------------------------------------------------------------------------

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
            if var.name in PER_CORNER:
                current = values.get(var.name, jnp.asarray(getattr(self.vehicle, var.name)))
                idx = jnp.array(CORNER_SETS[var.corners])
                values[var.name] = current.at[idx].set(x[i])
            else:
                values[var.name] = x[i]
        return self.vehicle.replace(**values)

    def design_from_vehicle(self, vehicle: Vehicle) -> jax.Array:
        """The design vector of ``vehicle`` (mean over the variable's corners), (n_variables,)."""
        out = []
        for var in self.variables:
            value = jnp.asarray(getattr(vehicle, var.name))
            if var.name in PER_CORNER:
                value = jnp.mean(value[..., jnp.array(CORNER_SETS[var.corners])], axis=-1)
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

    # -- objective and constraints ----------------------------------------------------------------

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """Names of the entries of :meth:`constraint_values`, in order."""
        names: list[str] = []
        multi = len(self.scenarios) > 1
        for s in self.scenarios:
            suffix = f"@{s.label}" if multi else ""
            if self.max_susp_defl_rms is not None:
                names += [f"susp_defl_rms_{c}{suffix}" for c in range(1, 5)]
            if self.max_tyre_load_ratio is not None:
                names += [f"tyre_load_ratio_{c}{suffix}" for c in range(1, 5)]
            if self.objective_kind == "target_band":
                names.append(f"comfort{suffix}")
        if self.frequency_band_hz is not None:
            names.append(f"{self.frequency_band_mode}_frequency")
        return tuple(names)

    def scenario_metrics(self, vehicle: Vehicle) -> tuple[Any, ...]:
        """:func:`ride_jax.ride_metrics` of ``vehicle`` in every scenario (a tuple)."""
        from ._frequency import ride_metrics

        return tuple(ride_metrics(vehicle, s.road(), speed=s.speed) for s in self.scenarios)

    def _weights(self) -> jax.Array:
        w = jnp.array([s.weight for s in self.scenarios])
        return w / jnp.sum(w)

    def evaluate(self, vehicle: Vehicle) -> tuple[jax.Array, jax.Array]:
        """Objective and constraint values from one evaluation of the metrics.

        Returns:
            ``(objective (), constraints (n_constraints,))``, as :meth:`objective` and
            :meth:`constraint_values`.
        """
        return self.evaluate_metrics(vehicle, self.scenario_metrics(vehicle))

    def evaluate_metrics(self, vehicle: Vehicle, metrics: Sequence[Any]) -> tuple:
        """:meth:`evaluate` from already computed :meth:`scenario_metrics` of ``vehicle``."""
        w = self._weights()
        comfort = jnp.stack([comfort_value(m) for m in metrics])
        if self.objective_kind == "comfort":
            objective = jnp.sum(w * comfort)
        elif self.minimise == "tyre_load":
            objective = jnp.sum(
                w * jnp.stack([jnp.sqrt(jnp.mean(m.tyre_load_ratio**2)) for m in metrics])
            )
        else:
            objective = jnp.sum(
                w * jnp.stack([jnp.sqrt(jnp.mean(m.susp_defl_rms**2)) for m in metrics])
            )
        g: list[jax.Array] = []
        for m, j in zip(metrics, comfort, strict=True):
            if self.max_susp_defl_rms is not None:
                g.append(m.susp_defl_rms / self.max_susp_defl_rms - 1.0)
            if self.max_tyre_load_ratio is not None:
                g.append(m.tyre_load_ratio / self.max_tyre_load_ratio - 1.0)
            if self.objective_kind == "target_band":
                g.append((j / self.target_aw - 1.0)[None])
        if self.frequency_band_hz is not None:
            lo, hi = self.frequency_band_hz
            f = mode_frequency(vehicle, self.frequency_band_mode)
            # Outside [lo, hi] iff f <= lo or f >= hi: the smaller of the two normalised margins.
            g.append(jnp.minimum(f / lo - 1.0, 1.0 - f / hi)[None])
        constraints = jnp.concatenate(g) if g else jnp.zeros((0,))
        return objective, constraints

    def objective(self, vehicle: Vehicle) -> jax.Array:
        """The scalar objective of ``vehicle`` (m/s^2 for ``"comfort"``); jit-able, vmappable."""
        return self.evaluate(vehicle)[0]

    def constraint_values(self, vehicle: Vehicle) -> jax.Array:
        """Normalised constraints, (n_constraints,), feasible iff all <= 0; jit-able, vmappable."""
        return self.evaluate(vehicle)[1]

    # -- files ------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain data (str, float, bool, lists, dicts) that :meth:`from_dict` reads back."""
        return {
            "objective": self.objective_kind,
            "target_aw": self.target_aw,
            "minimise": self.minimise,
            "max_susp_defl_rms": (
                False if self.max_susp_defl_rms is None else self.max_susp_defl_rms
            ),
            "max_tyre_load_ratio": (
                False if self.max_tyre_load_ratio is None else self.max_tyre_load_ratio
            ),
            "frequency_band_hz": (
                False if self.frequency_band_hz is None else list(self.frequency_band_hz)
            ),
            "frequency_band_mode": self.frequency_band_mode,
            "variables": [dataclasses.asdict(v) for v in self.variables],
            "scenarios": [dataclasses.asdict(s) for s in self.scenarios],
            "vehicle": self.vehicle.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "problem") -> DesignProblem:
        """Build a problem from :meth:`to_dict` data; missing keys take the defaults.

        A constraint is switched off with ``false`` (or JSON ``null``). ``vehicle`` holds vehicle
        fields (missing ones take the paper's values).

        Raises:
            ValueError: naming ``source`` for an unknown key or an invalid value.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{source} must hold a table of problem settings")
        known = {
            "objective",
            "target_aw",
            "minimise",
            "max_susp_defl_rms",
            "max_tyre_load_ratio",
            "frequency_band_hz",
            "frequency_band_mode",
            "variables",
            "scenarios",
            "vehicle",
        }
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown problem key {unknown[0]!r} in {source}; valid: {', '.join(sorted(known))}"
            )
        try:
            raw_vars = data.get("variables")
            if not isinstance(raw_vars, list) or not raw_vars:
                raise ValueError("variables must be a non-empty list of tables")
            variables = tuple(_from_table(DesignVariable, v, "variable") for v in raw_vars)
            raw_scen = data.get("scenarios", [{}])
            if not isinstance(raw_scen, list):
                raise ValueError("scenarios must be a list of tables")
            scenarios = tuple(_from_table(Scenario, s, "scenario") for s in raw_scen)
            vehicle = vehicle_from_mapping(data.get("vehicle", {}), source=f"{source} [vehicle]")
            kwargs: dict[str, Any] = {}
            for key, attr in (
                ("objective", "objective_kind"),
                ("target_aw", "target_aw"),
                ("minimise", "minimise"),
                ("max_susp_defl_rms", "max_susp_defl_rms"),
                ("max_tyre_load_ratio", "max_tyre_load_ratio"),
                ("frequency_band_mode", "frequency_band_mode"),
            ):
                if key in data:
                    kwargs[attr] = data[key]
            if "frequency_band_hz" in data:
                band = data["frequency_band_hz"]
                kwargs["frequency_band_hz"] = None if band in (None, False) else tuple(band)
            return cls(variables=variables, scenarios=scenarios, vehicle=vehicle, **kwargs)
        except (ValueError, TypeError) as err:
            raise ValueError(f"{err} (in {source})") from None


def _from_table(cls, table: Any, what: str):
    if not isinstance(table, Mapping):
        raise ValueError(f"each {what} must be a table, got {table!r}")
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - fields)
    if unknown:
        raise ValueError(f"unknown {what} key {unknown[0]!r}; valid: {', '.join(sorted(fields))}")
    return cls(**table)


def comfort_value(metrics: Any) -> jax.Array:
    """``J = sqrt((a_w,seat^2 + a_w,head^2) / 2)``, m/s^2, from :func:`ride_jax.ride_metrics`."""
    return jnp.sqrt(0.5 * (metrics.seat_aw**2 + metrics.head_aw**2))


def mode_frequency(vehicle: Vehicle, label: str) -> jax.Array:
    """Undamped natural frequency, Hz, of the mode labelled ``label`` (``ride_jax.MODE_LABELS``).

    Same labelling as :func:`ride_jax.modes` (dominant kinetic-energy DOF, distinct labels), from
    the symmetric eigenproblem only; differentiable for distinct frequencies.
    """
    from ._model import matrices

    mats = matrices(vehicle)
    freq, shapes = _undamped(mats.M, mats.K)
    energy = jnp.diag(mats.M)[:, None] * shapes**2
    label_index = _greedy_assign(jax.lax.stop_gradient(energy))
    return jnp.sum(jnp.where(label_index == MODE_LABELS.index(label), freq, 0.0))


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
        scenarios=(Scenario.from_class("C", 80.0),),
    )


def problem_with(
    problem: DesignProblem,
    *,
    vary: Sequence[str] | None = None,
    road_class: str | None = None,
    speed_kmh: float | None = None,
) -> DesignProblem:
    """``problem`` with other design variables and/or a single other scenario (CLI helper).

    ``vary`` names vehicle fields, optionally with ``_front`` / ``_rear``; a field already in the
    problem keeps its bounds, a new one gets [0.5, 2] x its base value.

    Raises:
        ValueError: for an unknown field.
    """
    if vary is not None:
        existing = {v.label: v for v in problem.variables}
        by_name = {v.name: v for v in problem.variables}
        variables = []
        for label in vary:
            label = label.strip()
            name, corners = label, "all"
            for axle in ("front", "rear"):
                if label.endswith(f"_{axle}") and label[: -len(axle) - 1] in PER_CORNER:
                    name, corners = label[: -len(axle) - 1], axle
            if label in existing:
                variables.append(existing[label])
            elif name in by_name:
                v = by_name[name]
                variables.append(DesignVariable(name, v.lower, v.upper, corners, v.scale))
            else:
                if name not in FIELD_NAMES:
                    raise ValueError(
                        f"--vary: {label!r} is not a vehicle field; valid fields: "
                        f"{', '.join(FIELD_NAMES)}"
                    )
                base = float(np.mean(np.asarray(getattr(problem.vehicle, name))))
                if base > 0:
                    lo, hi = 0.5 * base, 2.0 * base
                else:
                    lo, hi = base - 0.1, base + 0.1
                variables.append(DesignVariable(name, lo, hi, corners))
        problem = problem.replace(variables=tuple(variables))
    if road_class is not None or speed_kmh is not None:
        first = problem.scenarios[0]
        gd = first.gd_n0 if road_class is None else Scenario.from_class(road_class).gd_n0
        speed = first.speed_kmh if speed_kmh is None else speed_kmh
        scen = dataclasses.replace(first, gd_n0=gd, speed_kmh=speed, label="", weight=1.0)
        problem = problem.replace(scenarios=(scen,))
    return problem


# -- files ---------------------------------------------------------------------------------------


def _toml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int | float):
        return repr(float(value))
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_scalar(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} to TOML")


def _to_toml(data: Mapping[str, Any]) -> str:
    lines = ["# ride_jax design problem (SI units; see ride_jax/_problem.py)"]
    tables = []
    for key, value in data.items():
        if isinstance(value, Mapping):
            tables.append((key, value, False))
        elif isinstance(value, list) and value and isinstance(value[0], Mapping):
            tables.append((key, value, True))
        else:
            lines.append(f"{key} = {_toml_scalar(value)}")
    for key, value, array in tables:
        for table in value if array else [value]:
            lines.append("")
            lines.append(f"[[{key}]]" if array else f"[{key}]")
            lines.extend(f"{k} = {_toml_scalar(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


def save_problem(problem: DesignProblem, path: str | os.PathLike) -> None:
    """Write ``problem`` to a ``.toml`` or ``.json`` file (atomically); it loads back equal.

    Raises:
        ValueError: for another file suffix.
    """
    path = Path(path)
    data = problem.to_dict()
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = json.dumps(data, indent=2) + "\n"
    elif suffix == ".toml":
        text = _to_toml(data)
    else:
        raise ValueError(f"problem file {str(path)!r} must end in .toml or .json")
    write_text_atomic(path, text)


def load_problem(path: str | os.PathLike) -> DesignProblem:
    """Read a problem written by :func:`save_problem` (or by hand) from ``.toml`` or ``.json``.

    Raises:
        ValueError: if the file is missing, does not parse or holds an invalid problem.
    """
    path = Path(path)
    data = read_toml_or_json(path, what="problem file")
    return DesignProblem.from_dict(data, source=str(path))
