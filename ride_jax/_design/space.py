"""The design vocabulary: parameters, operating conditions and the bounded transform.

One spelling everywhere (library, problem files, command line):

- a **parameter** is a vehicle field with bounds and a scale, optionally restricted to some
  corners of a per-corner field: ``k_susp`` (all four corners move together), ``k_susp_front``
  (corners 1-2), ``k_susp_rear`` (3-4) or ``k_susp_1`` .. ``k_susp_4`` (one corner). On the command
  line and in :func:`parse_parameter`: ``NAME=LO:HI`` or ``NAME=LO:HI:log`` (``:linear``).
  :class:`Parameter` is the one type; ``ParameterRange`` (sweeps) and ``DesignVariable`` (design
  problems) are aliases that build a :class:`Parameter` with their historical argument order and
  default scale.
- an **operating condition** is a road at a speed, with a weight in a design problem's average
  and the settings of a time-domain run: :class:`Condition`, ``Condition.from_spec("iso8608:C",
  80.0)``. ``Drive`` is the same class; ``Scenario(gd_n0=..., speed_kmh=...)`` builds one on an
  ISO 8608 road (the historical problem-file spelling).
- the **bounded transform** maps a point of the unit box to a parameter's range in log or linear
  space (:func:`unit_to_value`, :func:`value_to_unit`); optimisers compose it with a sigmoid
  (:func:`to_design`, :func:`from_design`) so every iterate lies inside the bounds.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._road.roads import (
    ISO8608_CLASSES,
    TRACKS,
    ISO8608Road,
    Road,
    is_road,
    is_stationary,
    iso8608_road,
    parse_road_spec,
    road_label,
)
from .._vehicle.vehicle import (
    FIELD_NAMES,
    NONLINEAR_CORNER_FIELDS,
    PER_CORNER,
    field_info,
    paper_vehicle,
)

__all__ = [
    "CORNERS",
    "SCALES",
    "Parameter",
    "ParameterRange",
    "DesignVariable",
    "parse_parameter",
    "parse_range",
    "parameters",
    "Condition",
    "Drive",
    "Scenario",
    "unit_to_value",
    "value_to_unit",
    "to_design",
    "from_design",
]

# Corner selections of a per-corner field (0-based corner indices: FL, FR, RR, RL).
CORNERS: dict[str, tuple[int, ...]] = {
    "all": (0, 1, 2, 3),
    "front": (0, 1),
    "rear": (2, 3),
    **{str(i): (i - 1,) for i in range(1, 5)},
}
SCALES = ("log", "linear")
# Every field a parameter can name: the linear ones, and the nonlinear per-corner ones (stop gaps
# and stiffnesses, semi-active gains and limits; the base vehicle must have them set).
_CORNER_FIELDS = PER_CORNER | NONLINEAR_CORNER_FIELDS
PARAMETER_FIELDS: tuple[str, ...] = (*FIELD_NAMES, *sorted(NONLINEAR_CORNER_FIELDS))


# -- validation (-> _checks at merge) -------------------------------------------------------------


def _number(name: str, value: Any) -> float:  # -> _checks at merge
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def positive_number(name: str, value: Any, unit: str = "") -> float:  # -> _checks at merge
    value = _number(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be > 0 {unit}, got {value!r}".replace("  ", " "))
    return value


def check_field_values(field: str, values: Any) -> None:
    """Raise ``ValueError`` (the vehicle's own message) if a value is not allowed for ``field``.

    Checks the extremes of ``values`` (any shape) through :meth:`ride_jax.Vehicle.replace`, so the
    field's rule lives in one place (the vehicle).
    """
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size == 0:
        return
    bad = arr[~np.isfinite(arr)]
    probes = [float(bad[0])] if bad.size else [float(arr.min()), float(arr.max())]
    for value in probes:
        if field in NONLINEAR_CORNER_FIELDS:
            # The field alone (a stop needs its partner, a gain its law): the value's rule only.
            unit = field_info(field)[0]
            finite = math.isfinite(value) or (field.endswith("_gap") and value == math.inf)
            if not (value >= 0 and finite):
                raise ValueError(
                    f"{field} must be >= 0 {unit} and finite (a gap may be inf), got {value!r}"
                )
            continue
        paper_vehicle().replace(**{field: value})


def _split_label(label: str) -> tuple[str, str]:
    """``(field, corners)`` of a parameter spelling: ``k_susp_front`` -> ``("k_susp", "front")``."""
    if label in PARAMETER_FIELDS:
        return label, "all"
    field, _, part = label.rpartition("_")
    if field in _CORNER_FIELDS and part in CORNERS and part != "all":
        return field, part
    raise ValueError(
        f"unknown parameter {label!r}: not a vehicle field; give a vehicle field "
        f"({', '.join(PARAMETER_FIELDS)}), or a "
        "per-corner field with _front, _rear or _1.._4 (e.g. k_susp_front)"
    )


# -- parameters -----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One design parameter: a vehicle field (or some of its corners), bounds and a scale.

    Attributes:
        name: the parameter's spelling: a vehicle field (:data:`ride_jax.FIELD_NAMES`, or a
            nonlinear per-corner field: ``bump_stop_gap``, ``bump_stop_k``,
            ``rebound_stop_gap``, ``rebound_stop_k``, ``c_sky``, ``c_ground``, ``c_min``,
            ``c_max``, which the base vehicle must have set; a per-corner field then sets all
            four corners) or a per-corner field with ``_front``, ``_rear`` or ``_1`` .. ``_4``
            (``k_susp_front``, ``bump_stop_gap_rear``). Normalised to that spelling when
            ``corners`` is given separately.
        lower, upper: bounds in the field's unit, ``lower < upper``, both allowed field values.
        scale: ``"log"`` (needs ``lower > 0``; the default when it is) or ``"linear"``.
        corners: ``"all"``, ``"front"``, ``"rear"`` or ``"1"`` .. ``"4"``; default from ``name``.

    Raises:
        ValueError: for an unknown field or corner selection, ``lower >= upper``, a bound the
            field does not allow, an unknown scale, or a log scale with ``lower <= 0``.
    """

    name: str
    lower: float
    upper: float
    scale: str = ""
    corners: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"parameter name must be a string, got {self.name!r}")
        field, corners = _split_label(self.name.strip())
        given = str(self.corners) if self.corners != "" else ""
        if given:
            if given not in CORNERS:
                raise ValueError(
                    f"corners of {self.name} must be one of {', '.join(CORNERS)}, got {given!r}"
                )
            if corners != "all" and corners != given:
                raise ValueError(f"parameter {self.name!r} conflicts with corners={given!r}")
            if given != "all" and field not in _CORNER_FIELDS:
                raise ValueError(
                    f"corners={given!r} needs a per-corner field "
                    f"({', '.join(sorted(_CORNER_FIELDS))}), got {field!r}"
                )
            corners = given
        unit = field_info(field)[0]
        label = field if corners == "all" else f"{field}_{corners}"
        lower = _number(f"lower bound of {label}", self.lower)
        upper = _number(f"upper bound of {label}", self.upper)
        if not lower < upper:
            kind = "empty" if lower == upper else "reversed"
            raise ValueError(
                f"range of {label} is {kind}: need lower < upper, got {lower!r}:{upper!r} {unit}"
            )
        scale = self.scale or ("log" if lower > 0 else "linear")
        if scale not in SCALES:
            raise ValueError(
                f"scale of {label} must be one of {', '.join(SCALES)}, got {self.scale!r}"
            )
        if scale == "log" and not lower > 0:
            raise ValueError(
                f"log range of {label} needs lower > 0 (both bounds > 0), "
                f"got {lower!r}:{upper!r} {unit}"
            )
        try:
            check_field_values(field, [lower, upper])
        except ValueError as err:
            raise ValueError(f"range of {label}: {err}") from None
        object.__setattr__(self, "name", label)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "corners", corners)

    # names
    @property
    def label(self) -> str:
        """The parameter's spelling (same as ``name``)."""
        return self.name

    @property
    def field(self) -> str:
        """The vehicle field this parameter sets."""
        return _split_label(self.name)[0]

    @property
    def corner_index(self) -> tuple[int, ...] | None:
        """0-based corners set, or None for a field with one value."""
        return CORNERS[self.corners] if self.field in _CORNER_FIELDS else None

    @property
    def unit(self) -> str:
        return field_info(self.field)[0]

    @property
    def log(self) -> bool:
        return self.scale == "log"

    # historical spellings of the bounds (ParameterRange)
    @property
    def low(self) -> float:
        return self.lower

    @property
    def high(self) -> float:
        return self.upper

    def values(self, u: Any) -> np.ndarray:
        """Unit-interval samples ``u`` (any shape, in [0, 1]) mapped into the range."""
        return np.asarray(
            unit_to_value(jnp.asarray(u, dtype=float), self.lower, self.upper, self.log)
        )

    def with_bounds(self, lower: float, upper: float) -> Parameter:
        return dataclasses.replace(self, lower=lower, upper=upper)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "lower": self.lower, "upper": self.upper, "scale": self.scale}

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> Parameter:
        """From a problem-file table: ``name``, ``lower``/``upper`` (or ``low``/``high``),
        optional ``scale`` and ``corners``."""
        if not isinstance(table, Mapping):
            raise ValueError(f"each variable must be a table, got {table!r}")
        keys = {"name", "lower", "upper", "low", "high", "scale", "corners"}
        unknown = sorted(set(table) - keys)
        if unknown:
            raise ValueError(
                f"unknown variable key {unknown[0]!r}; valid: {', '.join(sorted(keys))}"
            )
        if "name" not in table:
            raise ValueError("a variable needs a name")
        lower = table.get("lower", table.get("low"))
        upper = table.get("upper", table.get("high"))
        if lower is None or upper is None:
            raise ValueError(f"variable {table['name']!r} needs lower and upper bounds")
        return cls(table["name"], lower, upper, table.get("scale", ""), table.get("corners", ""))


class _AliasMeta(type):
    """A historical name that builds a :class:`Parameter` and recognises every Parameter."""

    def __instancecheck__(cls, obj: object) -> bool:
        return isinstance(obj, Parameter)

    def __call__(cls, *args, **kwargs) -> Parameter:
        return cls._make(*args, **kwargs)


class ParameterRange(metaclass=_AliasMeta):
    """Alias of :class:`Parameter` for sweeps: ``ParameterRange(name, low, high, scale="linear")``.

    ``name`` takes the full spelling (``k_susp_front``); the default scale is linear.
    """

    @staticmethod
    def _make(name: str, low: float, high: float, scale: str = "linear") -> Parameter:
        return Parameter(name, low, high, scale)


class DesignVariable(metaclass=_AliasMeta):
    """Alias of :class:`Parameter` for design problems:
    ``DesignVariable(name, lower, upper, corners="all", scale="")`` (log scale when lower > 0)."""

    @staticmethod
    def _make(
        name: str, lower: float, upper: float, corners: str = "", scale: str = ""
    ) -> Parameter:
        return Parameter(name, lower, upper, scale, corners)


def parse_parameter(
    text: str, *, default_scale: str = "linear", option: str = "--vary"
) -> Parameter:
    """Parse ``NAME=LO:HI`` or ``NAME=LO:HI:log`` (also ``:linear``) into a :class:`Parameter`.

    Arguments:
        text: the spelling, e.g. ``"k_susp_front=8000:60000:log"``.
        default_scale: scale when the text gives none.
        option: the flag named in error messages.

    Raises:
        ValueError: naming the text and what is wrong with it.
    """
    if "=" not in text:
        raise ValueError(f"{option} takes NAME=LO:HI[:log], got {text!r}")
    name, _, spec = text.partition("=")
    parts = spec.split(":")
    if len(parts) not in (2, 3):
        raise ValueError(f"{option} {text!r}: the range must be LO:HI or LO:HI:log")
    scale = parts[2].strip() if len(parts) == 3 else default_scale
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"{option} {text!r}: LO and HI must be numbers") from None
    return Parameter(name.strip(), low, high, scale)


def parse_range(text: str) -> Parameter:
    """Alias of :func:`parse_parameter` (linear unless the text says ``:log``)."""
    return parse_parameter(text)


def parameters(items: Any) -> tuple[Parameter, ...]:
    """A design space: Parameters (or ``NAME=LO:HI[:log]`` strings, or ``(name, lo, hi[, scale])``
    tuples) with no field and corner set twice.

    Raises:
        ValueError: for an empty space, a bad item, or two parameters setting the same corner.
    """
    if isinstance(items, Parameter | str):
        items = (items,)
    out = []
    for item in items:
        if isinstance(item, str):
            item = parse_parameter(item)
        elif not isinstance(item, Parameter):
            item = ParameterRange(*item)
        out.append(item)
    if not out:
        raise ValueError("a design space needs at least one parameter")
    taken: dict[tuple[str, int | None], str] = {}
    for p in out:
        for c in p.corner_index or (None,):
            if (p.field, c) in taken:
                other = taken[(p.field, c)]
                where = "" if c is None else f" at corner {c + 1}"
                raise ValueError(
                    f"parameters {other!r} and {p.name!r} both set {p.field}{where}"
                    if other != p.name
                    else f"parameter {p.name!r} appears twice"
                )
            taken[(p.field, c)] = p.name
    return tuple(out)


# -- the bounded transform ------------------------------------------------------------------------


def _ends(lower, upper, log_scale):
    lower = jnp.asarray(lower, dtype=jnp.result_type(float))
    upper = jnp.asarray(upper, dtype=jnp.result_type(float))
    log_scale = jnp.asarray(log_scale, dtype=bool)
    a = jnp.where(log_scale, jnp.log(jnp.where(log_scale, lower, 1.0)), lower)
    b = jnp.where(log_scale, jnp.log(jnp.where(log_scale, upper, 1.0)), upper)
    return a, b, log_scale


def unit_to_value(u: jax.Array, lower, upper, log_scale) -> jax.Array:
    """``u`` in [0, 1] (any shape broadcasting with the bounds) to ``[lower, upper]``, uniform in
    ``log`` where ``log_scale`` and linear elsewhere (an overflow is inf, checked later)."""
    a, b, log_scale = _ends(lower, upper, log_scale)
    t = a + (b - a) * u
    return jnp.where(log_scale, jnp.exp(t), t)


def value_to_unit(x: jax.Array, lower, upper, log_scale) -> jax.Array:
    """Inverse of :func:`unit_to_value` (not clipped)."""
    a, b, log_scale = _ends(lower, upper, log_scale)
    t = jnp.where(log_scale, jnp.log(jnp.maximum(x, 1e-300)), x)
    return (t - a) / (b - a)


def to_design(z: jax.Array, lower, upper, log_scale) -> jax.Array:
    """Unconstrained ``z`` (n,) to a design ``x`` strictly inside ``[lower, upper]``."""
    return unit_to_value(jax.nn.sigmoid(z), lower, upper, log_scale)


def from_design(x: jax.Array, lower, upper, log_scale, *, margin: float = 0.01) -> jax.Array:
    """Inverse of :func:`to_design`; ``x`` at or beyond a bound maps ``margin`` inside it."""
    s = jnp.clip(value_to_unit(x, lower, upper, log_scale), margin, 1.0 - margin)
    return jnp.log(s) - jnp.log1p(-s)


# -- operating conditions -------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Condition:
    """One operating condition: a road at a constant speed (and how much it counts).

    Attributes:
        road: any road (:class:`~ride_jax.ISO8608Road` for the stationary metrics; any road for
            the time-domain metrics). Default: ISO 8608 class C, identical tracks.
        speed: forward speed, m/s (> 0).
        duration: time-domain run length, s (> 0).
        dt: time-domain step, s (> 0, < duration).
        t_start: time-domain statistics over ``t >= t_start``, s.
        seed: seed of a random road's realisation in the time domain.
        weight: weight in a design problem's average over conditions (> 0).
        label: short name used in constraint names; default from the road and speed.

    Raises:
        ValueError: for a bad speed, duration, step, start time or weight.
    """

    road: Road = dataclasses.field(default_factory=lambda: iso8608_road("C"))
    speed: float = 80.0 / 3.6
    duration: float = 10.0
    dt: float = 0.002
    t_start: float = 1.0
    seed: int = 0
    weight: float = 1.0
    label: str = ""

    def __post_init__(self):
        for name, unit in (("speed", "m/s"), ("duration", "s"), ("dt", "s")):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(
                    f"drive {name} must be a number > 0 {unit}, got {value!r}"
                ) from None
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"drive {name} must be > 0 {unit} and finite, got {value!r}")
            object.__setattr__(self, name, value)
        if not self.dt < self.duration:
            raise ValueError(
                f"drive dt must be < duration, got dt={self.dt!r} s, duration={self.duration!r} s"
            )
        t_start = float(self.t_start)
        if not 0.0 <= t_start < self.duration:
            raise ValueError(
                f"drive t_start must be in [0, duration={self.duration!r}) s, got {t_start!r}"
            )
        object.__setattr__(self, "t_start", t_start)
        seed = self.seed  # as the command line's seeds: jax.random.key takes [0, 2^63)
        if isinstance(seed, int | np.integer) and not 0 <= seed <= 2**63 - 1:
            raise ValueError(f"drive seed must be an integer in [0, 2^63 - 1], got {seed}")
        object.__setattr__(self, "weight", positive_number("scenario weight", self.weight))
        if not self.label:
            road = road_label(self.road)  # "class C", "bump", a file's name ...
            object.__setattr__(self, "label", f"{road} {self.speed_kmh:g} km/h")

    @property
    def speed_kmh(self) -> float:
        """Forward speed, km/h."""
        return self.speed * 3.6

    @property
    def tracks(self) -> str | None:
        """Left/right track model of the road, or None for a road without one."""
        return getattr(self.road, "tracks", None)

    # ISO 8608 fields of the historical Scenario spelling.
    def _iso(self, name: str) -> float:
        if not (is_stationary(self.road) and hasattr(self.road, name)):
            raise AttributeError(f"{name}: the condition's road is not an ISO 8608 road")
        return float(getattr(self.road, name))

    gd_n0 = property(lambda self: self._iso("gd_n0"), doc="G_d(n0), m^3 (ISO 8608 road).")
    waviness = property(lambda self: self._iso("waviness"), doc="ISO 8608 exponent w.")
    n_min = property(lambda self: self._iso("n_min"), doc="cycles/m (ISO 8608 road).")
    n_max = property(lambda self: self._iso("n_max"), doc="cycles/m (ISO 8608 road).")
    n_coherence = property(lambda self: self._iso("n_coherence"), doc="cycles/m.")

    def replace(self, **changes: Any) -> Condition:
        """A copy with some attributes changed (``speed_kmh`` and ``tracks`` accepted too)."""
        if "speed_kmh" in changes:
            changes["speed"] = positive_number("speed_kmh", changes.pop("speed_kmh"), "km/h") / 3.6
        if "tracks" in changes:
            changes["road"] = dataclasses.replace(
                changes.get("road", self.road), tracks=changes.pop("tracks")
            )
        if ("road" in changes or "speed" in changes) and "label" not in changes:
            changes["label"] = ""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_spec(
        cls,
        road: str = "iso8608:C",
        speed_kmh: float = 80.0,
        *,
        tracks: str = "identical",
        **kwargs,
    ) -> Condition:
        """A condition from a road SPEC (:func:`ride_jax.parse_road_spec`) and a speed in km/h.

        Arguments:
            road: ``iso8608:CLASS[:SEED]``, ``sine:...``, ``bump:...``, ``profile:FILE``,
                ``crg:FILE`` ...
            speed_kmh: km/h (> 0).
            tracks: left/right tracks of a random road (:data:`ride_jax._road.roads.TRACKS`).
            kwargs: other :class:`Condition` attributes (``weight``, ``duration`` ...).
        """
        road_, seed = parse_road_spec(road, tracks=tracks)
        kwargs.setdefault("seed", seed)
        try:
            speed = float(speed_kmh) / 3.6
        except (TypeError, ValueError):
            raise ValueError(f"speed_kmh must be a number > 0 km/h, got {speed_kmh!r}") from None
        return cls(road=road_, speed=speed, **kwargs)

    @classmethod
    def from_scenario(cls, scenario: Condition, **kwargs) -> Condition:
        """The same condition with some time-domain settings changed (historical spelling)."""
        return dataclasses.replace(scenario, **kwargs)

    @classmethod
    def from_class(cls, road_class: str = "C", speed_kmh: float = 80.0, **kwargs) -> Condition:
        """A condition on the geometric-mean road of an ISO 8608 class ``"A"`` .. ``"H"``."""
        return Scenario(gd_n0=iso8608_road(road_class).gd_n0, speed_kmh=speed_kmh, **kwargs)

    def to_dict(self) -> dict[str, Any]:
        """Problem-file table: ``road`` (spec) or the ISO 8608 fields, ``speed_kmh``, ``tracks``
        (ISO 8608 roads), ``weight``, ``label``, and the time-domain settings ``duration``,
        ``dt``, ``t_start``, ``seed`` where they differ from the defaults.

        Raises:
            ValueError: for a road that a problem file cannot hold (ISO 8608, sine and event
                roads as parsed from a spec are held, and profiles and CRG roads read from a
                file; profiles made from arrays are not).
        """
        out: dict[str, Any]
        if is_stationary(self.road):
            spec = self.road.spec()
            if spec is not None:
                out = {"road": spec}
            else:  # off the classes: the road's own fields
                iso = ("gd_n0", "waviness", "n_min", "n_max", "n_coherence")
                out = {f: self._iso(f) for f in iso}
            out.update(speed_kmh=self.speed_kmh, tracks=self.road.tracks, weight=self.weight)
        else:
            out = {"road": road_spec(self.road), "speed_kmh": self.speed_kmh, "weight": self.weight}
        out["label"] = self.label
        for name in _TIME_SETTINGS:
            value = getattr(self, name)
            if value != _TIME_DEFAULTS[name]:
                out[name] = value
        return out

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], *, folder: str | None = None) -> Condition:
        """From a problem-file table: ``road = "iso8608:C"`` (or ``"iso8608:C:SEED"``, or for a
        time-domain problem any spec such as ``"bump:0.06:0.5"``, ``"crg:FILE"`` or
        ``"profile:FILE"``) or the ISO 8608 fields (``gd_n0``, ``waviness``, ``n_min``,
        ``n_max``, ``n_coherence``), ``speed_kmh``, ``tracks``, ``weight``, ``label``, and the
        time-domain settings ``duration``, ``dt``, ``t_start`` (s) and ``seed`` (the random road's
        realisation). A relative ``FILE`` is taken from ``folder`` (the problem file's folder)
        when given."""
        if not isinstance(table, Mapping):
            raise ValueError(f"each scenario must be a table, got {table!r}")
        iso = ("gd_n0", "waviness", "n_min", "n_max", "n_coherence")
        keys = {"road", "speed_kmh", "tracks", "weight", "label", *iso, *_TIME_SETTINGS}
        unknown = sorted(set(table) - keys)
        if unknown:
            raise ValueError(
                f"unknown scenario key {unknown[0]!r}; valid: {', '.join(sorted(keys))}"
            )
        rest = {k: table[k] for k in ("weight", "label") if k in table}
        timed = {k: table[k] for k in _TIME_SETTINGS if k in table}
        if "seed" in timed and (
            isinstance(timed["seed"], bool) or not isinstance(timed["seed"], int)
        ):
            raise ValueError(f"scenario seed must be an integer, got {timed['seed']!r}")
        tracks = table.get("tracks", "identical")
        if "road" in table:
            given = [k for k in iso if k in table]
            if given:
                raise ValueError(f"scenario: give road or {given[0]}, not both")
            spec = table["road"]
            if not isinstance(spec, str):
                raise ValueError(f"scenario road must be a road spec (iso8608:CLASS), got {spec!r}")
            spec = spec_in_folder(spec, folder)
            return cls.from_spec(spec, table.get("speed_kmh", 80.0), tracks=tracks, **rest, **timed)
        cond = Scenario(
            **{k: table[k] for k in iso if k in table},
            speed_kmh=table.get("speed_kmh", 80.0),
            tracks=tracks,
            **rest,
        )
        return dataclasses.replace(cond, **timed) if timed else cond


_TIME_SETTINGS = ("duration", "dt", "t_start", "seed")
_TIME_DEFAULTS = {
    f.name: f.default for f in dataclasses.fields(Condition) if f.name in _TIME_SETTINGS
}


FILE_ROADS = ("crg", "profile")  # road SPEC kinds that name a file


def file_road(road: Road) -> bool:
    """True for a road read from a file that a ``crg:FILE`` or ``profile:FILE`` SPEC rebuilds."""
    spec = road.spec() if is_road(road) else None
    return spec is not None and spec.partition(":")[0] in FILE_ROADS


def spec_in_folder(spec: str, folder: str | os.PathLike | None) -> str:
    """``spec`` with a relative ``crg:FILE`` / ``profile:FILE`` path taken from ``folder`` (a
    normalised absolute path); other specs, absolute paths and ``folder=None`` unchanged."""
    kind, sep, path = spec.partition(":")
    if folder is None or kind not in FILE_ROADS or not path or os.path.isabs(path):
        return spec
    return f"{kind}{sep}{os.path.normpath(os.path.join(os.path.abspath(folder), path))}"


def spec_relative_to(spec: str, folder: str | os.PathLike) -> str:
    """``spec`` with a ``crg:FILE`` / ``profile:FILE`` path written relative to ``folder`` (where
    a problem file is saved, so that its folder can move with its roads); others unchanged."""
    kind, sep, path = spec.partition(":")
    if kind not in FILE_ROADS or not path:
        return spec
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(folder))
    return f"{kind}{sep}{rel.replace(os.sep, '/')}"


def road_spec(road: Road) -> str:
    """The road SPEC (:func:`ride_jax.parse_road_spec`) that builds ``road``.

    Raises:
        ValueError: for a road no spec builds (a profile made from arrays, a CRG road with its
            own ``half_track``, an event not at the default position).
    """
    spec = road.spec()  # each road kind knows its own (Road.spec)
    if spec is None:
        raise ValueError(road.spec_error())
    return spec


Drive = Condition  # historical name (sweeps); the same class


class Scenario(
    metaclass=type(
        "_ScenarioMeta",
        (type,),
        {
            "__instancecheck__": lambda cls, obj: isinstance(obj, Condition),
            "__call__": lambda cls, *a, **k: cls._make(*a, **k),
        },
    )
):
    """Alias building a :class:`Condition` on an ISO 8608 road (the historical spelling):
    ``Scenario(gd_n0=256e-6, speed_kmh=80.0, weight=1.0, waviness=2.0, n_min=0.01, n_max=10.0,
    tracks="identical", n_coherence=0.2, label="")``; ``Scenario.from_class("C", 80.0)``."""

    @staticmethod
    def _make(
        gd_n0: float = ISO8608_CLASSES["C"],
        speed_kmh: float = 80.0,
        weight: float = 1.0,
        waviness: float = 2.0,
        n_min: float = 0.01,
        n_max: float = 10.0,
        tracks: str = "identical",
        n_coherence: float = 0.2,
        label: str = "",
    ) -> Condition:
        for name, value, unit in (
            ("gd_n0", gd_n0, "m^3"),
            ("speed_kmh", speed_kmh, "km/h"),
            ("waviness", waviness, ""),
            ("n_min", n_min, "cycles/m"),
            ("n_max", n_max, "cycles/m"),
            ("n_coherence", n_coherence, "cycles/m"),
        ):
            positive_number(f"scenario {name}", value, unit)
        if not float(n_min) < float(n_max):
            raise ValueError(
                f"scenario n_min must be < n_max, got {n_min!r} and {n_max!r} cycles/m"
            )
        if tracks not in TRACKS:
            raise ValueError(f"scenario tracks must be one of {', '.join(TRACKS)}, got {tracks!r}")
        road = ISO8608Road(
            gd_n0=float(gd_n0),
            waviness=float(waviness),
            n_min=float(n_min),
            n_max=float(n_max),
            n_coherence=float(n_coherence),
            tracks=tracks,
        )
        return Condition(road=road, speed=float(speed_kmh) / 3.6, weight=weight, label=label)

    @staticmethod
    def from_class(road_class: str = "C", speed_kmh: float = 80.0, **kwargs) -> Condition:
        """A condition on the geometric-mean road of an ISO 8608 class ``"A"`` .. ``"H"``."""
        return Condition.from_class(road_class, speed_kmh, **kwargs)


def conditions(items: Sequence[Any]) -> tuple[Condition, ...]:
    """Conditions from Conditions or ``(spec, speed_kmh)`` pairs."""
    out = []
    for item in items:
        if not isinstance(item, Condition):
            item = Condition.from_spec(*item)
        out.append(item)
    return tuple(out)
