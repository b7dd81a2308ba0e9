"""The vehicle: every parameter of the paper's 10-DOF model, as one immutable PyTree.

Coordinates and signs (used everywhere in ride_jax, stated once here):

- Body frame of the paper: ``x`` rearward, ``y`` to the right, ``z`` up, origin at the sprung-mass
  centre of gravity (CG). Public geometry fields are positive distances (``l_front``, ``l_rear``,
  ``half_track``) or positions with the sign stated (``x_seat`` positive forward of the CG,
  ``y_seat`` positive to the right of it), so nobody has to remember that ``x`` points backwards.
- Corners: 1 front left, 2 front right, 3 rear right, 4 rear left (the paper's numbering, eqs.
  7-10).
- Pitch ``theta`` is positive nose down, roll ``phi`` positive right side up. The vertical
  displacement of a body point at paper coordinates ``(x, y)`` is ``z_s + x theta + y phi``.
- Every displacement is measured from static equilibrium (gravity only enters
  :func:`ride_jax.static_equilibrium`).

Per-corner fields hold 4 values (a scalar given to the constructor sets all four). A batch of
vehicles is the same type with a leading axis on every leaf: ``jax.tree.map(jnp.stack, *vehicles)``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import (
    RULE_TEXT,
    as_jax_arrays,
    check_rule,
    float_array,
    holds,
)
from .._io import read_toml_or_json, to_toml, write_text_atomic
from .occupants import (
    BODY_MODELS,
    Occupant,
    check_body_model,
    check_occupant_fields,
    given_by_hand,
    occupant_from_mapping,
    occupant_is_valid,
)
from .suspension import (
    FLAT_KEYS,
    NONLINEAR_ARRAYS,
    NONLINEAR_FIELDS,
    PARTS,
    SEMI_ACTIVE_LAWS,
    BumpStops,
    DamperTable,
    ReboundStops,
    SemiActiveControl,
    check_parts,
    part_values,
)

__all__ = [
    "Vehicle",
    "paper_vehicle",
    "load_vehicle",
    "save_vehicle",
    "is_valid",
    "check_field",
    "has_nonlinear",
    "has_extra_dofs",
    "leaf_names",
    "BumpStops",
    "ReboundStops",
    "DamperTable",
    "SemiActiveControl",
]

# name -> (unit, rule, per-corner, description). Rules: "pos" > 0, "nonneg" >= 0, "real" finite.
_FIELDS: dict[str, tuple[str, str, bool, str]] = {
    "m_sprung": ("kg", "pos", False, "sprung mass (body) M_s"),
    "I_roll": ("kg m^2", "pos", False, "sprung-mass roll inertia about the longitudinal axis I_xx"),
    "I_pitch": ("kg m^2", "pos", False, "sprung-mass pitch inertia about the lateral axis I_yy"),
    "m_unsprung": ("kg", "pos", True, "unsprung mass per corner m_1..m_4"),
    "k_susp": ("N/m", "pos", True, "suspension spring stiffness per corner K_s1..K_s4"),
    "c_susp": ("N s/m", "nonneg", True, "suspension damping per corner C_s1..C_s4"),
    "k_tyre": ("N/m", "pos", True, "tyre vertical stiffness per corner K_p1..K_p4"),
    "c_tyre": ("N s/m", "nonneg", True, "tyre vertical damping per corner (0 in the paper)"),
    "k_arb_front": ("N m/rad", "nonneg", False, "front anti-roll bar, per rad of axle roll"),
    "k_arb_rear": ("N m/rad", "nonneg", False, "rear anti-roll bar, per rad of axle roll"),
    "m_seat": ("kg", "pos", False, "seat mass m_b"),
    "k_seat": ("N/m", "pos", False, "seat stiffness, sprung mass to seat, K_banco"),
    "c_seat": ("N s/m", "nonneg", False, "seat damping, sprung mass to seat, C_banco"),
    "m_body": ("kg", "pos", False, "driver body mass m_c"),
    "k_body": ("N/m", "pos", False, "driver body stiffness, seat to body, K_c"),
    "c_body": ("N s/m", "nonneg", False, "driver body damping, seat to body, C_c"),
    "m_head": ("kg", "pos", False, "driver head mass m_H"),
    "k_head": ("N/m", "pos", False, "driver head stiffness, body to head, K_H"),
    "c_head": ("N s/m", "nonneg", False, "driver head damping, body to head, C_H"),
    "l_front": ("m", "pos", False, "CG to front axle, l_d"),
    "l_rear": ("m", "pos", False, "CG to rear axle, l_t"),
    "half_track": ("m", "pos", True, "lateral distance from the centre line to each corner"),
    "x_seat": ("m", "real", False, "seat attachment, longitudinal, positive forward of the CG"),
    "y_seat": ("m", "real", False, "seat attachment, lateral, positive to the right of the CG"),
    # Issue 16: fore-aft and lateral seat accelerations (seat_acc_x, seat_acc_y).
    "h_seat": (
        "m",
        "real",
        False,
        "seat surface height above the sprung-mass CG (pitch, roll axes)",
    ),
}

FIELD_NAMES: tuple[str, ...] = tuple(_FIELDS)
PER_CORNER: frozenset[str] = frozenset(n for n, spec in _FIELDS.items() if spec[2])

_PAPER_VALUES: dict[str, float] = {
    # Table 1 of the paper.
    "m_sprung": 1513.0,
    "I_roll": 637.26,
    "I_pitch": 2443.26,  # printed as "inertia in direction z" (erratum, docs/model.md)
    "m_unsprung": 50.0,
    "k_susp": 15000.0,
    "c_susp": 200.0,
    "k_tyre": 150000.0,
    "c_tyre": 0.0,
    "k_arb_front": 0.0,
    "k_arb_rear": 0.0,
    "m_seat": 7.7,
    "k_seat": 13000.0,
    "c_seat": 50.0,
    "m_body": 63.0,
    "k_body": 13000.0,
    "c_body": 50.0,
    "m_head": 5.5,
    "k_head": 13000.0,
    "c_head": 50.0,
    # Table 2 and the text (seat 0.1 m from the CG in x and in y).
    "l_front": 1.2218,
    "l_rear": 1.2886,
    "half_track": 0.5,
    "x_seat": 0.1,
    "y_seat": 0.1,
    # Not in the paper. In a saloon car the seat cushion surface (about 0.1 m below the H-point,
    # itself roughly 0.5 m above the road) and the sprung-mass CG (roughly 0.5-0.55 m) lie within
    # about 0.1 m of each other (docs/guides/whole-body.md). 0 puts the seat-pad accelerometer on
    # the pitch and roll axes: the fore-aft and lateral accelerations are then the gravity tilt
    # alone, -g theta and g phi; set the measured height of a real package.
    "h_seat": 0.0,
}

_RULE_TEXT = RULE_TEXT  # kept for modules that still import it (use ride_jax._checks)


def field_rule(name: str) -> str:
    """The validity rule of a vehicle field: ``"pos"`` (> 0), ``"nonneg"`` (>= 0), ``"real"``."""
    return _FIELDS[name][1]


def check_field(name: str, value: Any) -> None:
    """Raise ValueError if a concrete value breaks the field's rule (tracers pass unchecked).

    Raises:
        ValueError: ``"k_susp must be > 0 N/m and finite, got -5.0"``.
    """
    unit, rule, _, _ = _FIELDS[name]
    check_rule(name, value, rule, unit)


def is_valid(vehicle: Vehicle) -> jax.Array:
    """Traceable validity of a (batch of) vehicle(s): every field obeys its rule.

    Masses, inertias, stiffnesses and distances finite and > 0, dampings and anti-roll bars
    finite and >= 0, seat position finite. This is what the constructor checks on concrete
    values; inside ``jax.jit``/``vmap`` it is the mask :func:`ride_jax.assemble` uses to turn an
    invalid design into NaN.

    Returns:
        bool array of the vehicle's batch shape.
    """
    ok = jnp.asarray(True)
    for name in FIELD_NAMES:
        field_ok = holds(getattr(vehicle, name), _FIELDS[name][1])
        if name in PER_CORNER:
            field_ok = jnp.all(field_ok, axis=-1)
        ok = ok & field_ok
    for occupant in getattr(vehicle, "occupants", ()):
        ok = ok & occupant_is_valid(occupant)
    return ok


def check_occupants(v: Any) -> None:
    """Raise the constructor's ValueError for a concrete invalid occupant field."""
    for occupant in v.occupants:
        check_occupant_fields(occupant)


def has_extra_dofs(v: Any) -> bool:
    """True if a vehicle has more than the paper's 10 DOF (extra occupants, or a driver body
    other than the paper's chain): its frequency response then takes the dense solve path."""
    return bool(v.occupants) or v.driver_body != "paper"


def _occupants_post_init(v: Any) -> None:
    """Validate ``occupants`` (a tuple of Occupant, unique names) and ``driver_body``."""
    check_body_model(v.driver_body, "driver_body")
    occupants = v.occupants
    if isinstance(occupants, Occupant):
        occupants = (occupants,)
    if not isinstance(occupants, tuple | list) or not all(
        isinstance(o, Occupant) for o in occupants
    ):
        raise ValueError(
            f"occupants must be a tuple of ride_jax.Occupant (the extra occupants), got "
            f"{occupants!r}"
        )
    names = [o.name for o in occupants]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"occupant names must be unique, got {dup[0]!r} twice")
    object.__setattr__(v, "occupants", tuple(occupants))
    if (occupants or v.driver_body != "paper") and has_nonlinear(v):
        raise ValueError(
            "nonlinear elements (stops, lift-off, damper tables, semi-active) are not supported "
            "with extra occupants or a non-paper driver_body yet; use one or the other"
        )


def _as_field(name: str, value: Any) -> jax.Array:
    """Convert, broadcast (per-corner fields to a trailing axis of 4) and validate one field."""
    if isinstance(value, str | bytes) or value is None:
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        arr = float_array(value)  # numpy for a concrete value, until the transfer at the end
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number, got {value!r}") from err
    concrete = isinstance(arr, np.ndarray)
    if concrete:
        check_field(name, arr)
    if name in PER_CORNER:
        if arr.ndim == 0 or arr.shape[-1] == 1:
            xp = np if concrete else jnp  # an eager jnp.broadcast_to compiles a program
            arr = xp.broadcast_to(arr[..., None] if arr.ndim == 0 else arr, (*arr.shape[:-1], 4))
        elif arr.shape[-1] != 4:
            raise ValueError(
                f"{name} is per corner: give 1 or 4 values (front left, front right, "
                f"rear right, rear left), got {arr.shape[-1]} values"
            )
    return as_jax_arrays(arr) if concrete else arr


# === Nonlinear elements (issue 15) ================================================================
# The parts (BumpStops, ReboundStops, DamperTable, SemiActiveControl) and their checks live in
# ride_jax._vehicle.suspension; here: the flat keys' file and --set parsing. A vehicle with none of
# them (all parts None, tyre_lift_off False) is the linear model, simulated exactly as before.
_NONLINEAR_FIELDS = NONLINEAR_FIELDS
NONLINEAR_FIELD_NAMES: tuple[str, ...] = tuple(_NONLINEAR_FIELDS)
_NONLINEAR_ARRAYS = NONLINEAR_ARRAYS
# Nonlinear fields with one value per corner (a design parameter can name some corners of them).
NONLINEAR_CORNER_FIELDS: frozenset[str] = frozenset(
    n for n, spec in _NONLINEAR_FIELDS.items() if spec[1] in ("corner", "gain")
)


def has_nonlinear(v: Any) -> bool:
    """True if a vehicle has any nonlinear element (then ride_jax._response.nonlinear simulates
    it)."""
    return any(getattr(v, field) is not None for field in PARTS) or bool(v.tyre_lift_off)


def _nonlinear_to_dict(v: Any) -> dict[str, Any]:
    """The set nonlinear fields as plain values (nothing for a linear vehicle)."""
    out: dict[str, Any] = {}
    for name in _NONLINEAR_ARRAYS:
        value = getattr(v, name)
        if value is not None:
            out[name] = _exact_floats(value)
    if v.tyre_lift_off:
        out["tyre_lift_off"] = True
    if v.semi_active is not None:
        out["semi_active"] = v.semi_active
    return out


def _nonlinear_from_mapping(data: dict[str, Any], source: str) -> dict[str, Any]:
    """Pop the nonlinear entries (flat names and ``[damper.front]``/``[damper.rear]`` tables)."""
    out: dict[str, Any] = {}
    damper = data.pop("damper", None)
    if damper is not None:
        if not isinstance(damper, dict) or set(damper) - {"front", "rear"}:
            raise ValueError(f"[damper] in {source} takes tables [damper.front] and [damper.rear]")
        for axle, table in damper.items():
            if not isinstance(table, dict) or set(table) != {"velocity", "force"}:
                raise ValueError(
                    f"[damper.{axle}] in {source} needs exactly velocity = [...] and force = [...]"
                )
            for key, value in table.items():
                data[f"damper_{axle}_{key}"] = value
    for name in NONLINEAR_FIELD_NAMES:
        if name not in data:
            continue
        value = data.pop(name)
        kind = _NONLINEAR_FIELDS[name][1]
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{name} in {source} must be true or false, got {value!r}")
        elif kind == "law":
            if value not in SEMI_ACTIVE_LAWS:
                raise ValueError(
                    f"semi_active in {source} must be one of {', '.join(SEMI_ACTIVE_LAWS)}, got "
                    f"{value!r}"
                )
        else:
            items = value if isinstance(value, list) else [value]
            if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in items):
                raise ValueError(
                    f"{name} in {source} must be a number or a list of numbers, got {value!r}"
                )
            if kind != "table" and len(items) not in (1, 4):
                raise ValueError(f"{name} in {source} takes 1 or 4 values, got {len(items)} values")
        out[name] = value
    return out


def _nonlinear_assignment(name: str, raw: str) -> Any:
    """Parse the VALUE of ``--set NAME=VALUE`` for a nonlinear field."""
    kind = _NONLINEAR_FIELDS[name][1]
    text = raw.strip()
    if kind == "bool":
        if text.lower() not in ("true", "false", "1", "0"):
            raise ValueError(f"{name} must be true or false, got {raw!r}")
        return text.lower() in ("true", "1")
    if kind == "law":
        if text not in SEMI_ACTIVE_LAWS:
            raise ValueError(
                f"semi_active must be one of {', '.join(SEMI_ACTIVE_LAWS)}, got {raw!r}"
            )
        return text
    try:
        numbers = [float(p) for p in text.split(",")]
    except ValueError:
        raise ValueError(
            f"{name} must be a number or comma-separated numbers, got {raw!r}"
        ) from None
    if kind != "table" and len(numbers) not in (1, 4):
        raise ValueError(f"{name} takes 1 or 4 comma-separated values, got {len(numbers)}: {raw!r}")
    return numbers if (kind == "table" or len(numbers) > 1) else numbers[0]


# === end of the nonlinear block ===================================================================


@dataclasses.dataclass(frozen=True, eq=False, init=False)
class Vehicle:
    """Parameters of the 10-DOF full-car model with a seated driver (SI units throughout).

    Construct with keyword arguments (every field defaults to the paper's value), or start from
    :func:`paper_vehicle` and :meth:`replace`. Concrete values are checked: masses, inertias,
    stiffnesses and distances must be > 0, dampings and anti-roll bars >= 0, all finite.

    **Fields** (unit; paper symbol):

    - ``m_sprung`` (kg; M_s), ``I_roll`` (kg m^2; I_xx), ``I_pitch`` (kg m^2; I_yy)
    - ``m_unsprung`` (kg; m_1..m_4), per corner
    - ``k_susp`` (N/m; K_s1..4), ``c_susp`` (N s/m; C_s1..4), per corner
    - ``k_tyre`` (N/m; K_p1..4), ``c_tyre`` (N s/m; 0 in the paper), per corner
    - ``k_arb_front``, ``k_arb_rear`` (N m/rad of axle roll, where axle roll is the difference of
      the two suspension deflections over the track; 0 in the paper)
    - ``m_seat`` (kg; m_b), ``k_seat`` (N/m; K_banco), ``c_seat`` (N s/m; C_banco)
    - ``m_body`` (kg; m_c), ``k_body`` (N/m; K_c), ``c_body`` (N s/m; C_c)
    - ``m_head`` (kg; m_H), ``k_head`` (N/m; K_H), ``c_head`` (N s/m; C_H)
    - ``l_front`` (m; l_d, CG to front axle), ``l_rear`` (m; l_t, CG to rear axle)
    - ``half_track`` (m; b_d1, b_d2, b_t2, b_t1: centre line to corner 1..4), per corner
    - ``x_seat`` (m, positive forward of the CG; x_banco), ``y_seat`` (m, positive to the right;
      y_banco)
    - ``h_seat`` (m, positive up): height of the seat surface above the sprung-mass CG, where the
      pitch and roll axes pass; sets the fore-aft and lateral seat accelerations
      ``seat_acc_x = h theta'' - g theta``, ``seat_acc_y = -h phi'' + g phi`` (not in the paper;
      default 0, docs/guides/whole-body.md)

    Corners are 1 front left, 2 front right, 3 rear right, 4 rear left.

    **Occupants** (issue 16; default: the driver alone, the paper's 10 DOF):

    - ``occupants``: tuple of :class:`~ride_jax.Occupant`, the *extra* occupants (passenger,
      rear seats), each with its own seat and body chain; their DOFs follow the ten paper DOFs
      and their channels carry an ``@name`` suffix (``seat_acc@passenger``)
    - ``driver_body`` (static): the driver's body model, ``"paper"`` (the fields ``m_body`` ...
      ``c_head``) or ``"boileau-rakheja"`` (the four-mass biodynamic model of
      ``ride_jax._vehicle.occupants``, whose published values replace ``m_body``, ``k_body``,
      ``c_body``, ``m_head``, ``k_head``, ``c_head``; the driver's seat fields still apply)

    **Nonlinear elements** (optional, default absent; any of them makes :func:`ride_jax.simulate`
    integrate the nonlinear model of ``ride_jax._response.nonlinear``):

    - ``bump_stop_gap`` (m of compression from static equilibrium, inf = none) with
      ``bump_stop_k`` (N/m); ``rebound_stop_gap`` (m of extension) with ``rebound_stop_k``
      (N/m), per corner
    - ``tyre_lift_off`` (static bool): total tyre load >= 0 (the tyre cannot pull)
    - ``damper_front_velocity``/``damper_front_force`` and ``damper_rear_...``: piecewise-linear
      damper tables (m/s of suspension extension, N of tension: rebound positive, compression
      negative; strictly increasing velocity, non-decreasing force through (0, 0), linear
      extrapolation), replacing ``c_susp`` on that axle
    - ``semi_active`` (static: ``"skyhook"``, ``"groundhook"``, ``"hybrid"``) with gains
      ``c_sky``, ``c_ground`` and limits ``c_min``, ``c_max`` (N s/m, per corner), replacing
      ``c_susp`` on all corners

    These flat keys are given and read as above; the vehicle holds them as parts, sub-PyTrees
    of ``ride_jax._vehicle.suspension`` that can also be given whole: ``bump_stops``
    (:class:`BumpStops`: ``gap``, ``k``), ``rebound_stops``, ``damper_front`` and
    ``damper_rear`` (:class:`DamperTable`: ``velocity``, ``force``) and ``semi_active_control``
    (:class:`SemiActiveControl`: static ``law``, ``c_sky``, ``c_ground``, ``c_min``, ``c_max``).

    **PyTree**: registered with :func:`jax.tree_util.register_dataclass`; array fields (and the
    parts' arrays) are leaves, ``tyre_lift_off``, ``driver_body`` and the semi-active law static.
    JAX rebuilds a vehicle by calling the class with every field: such a call stores the leaves
    as given, unchecked (see ``_is_rebuild``).
    """

    m_sprung: jax.Array = _PAPER_VALUES["m_sprung"]
    I_roll: jax.Array = _PAPER_VALUES["I_roll"]
    I_pitch: jax.Array = _PAPER_VALUES["I_pitch"]
    m_unsprung: jax.Array = _PAPER_VALUES["m_unsprung"]
    k_susp: jax.Array = _PAPER_VALUES["k_susp"]
    c_susp: jax.Array = _PAPER_VALUES["c_susp"]
    k_tyre: jax.Array = _PAPER_VALUES["k_tyre"]
    c_tyre: jax.Array = _PAPER_VALUES["c_tyre"]
    k_arb_front: jax.Array = _PAPER_VALUES["k_arb_front"]
    k_arb_rear: jax.Array = _PAPER_VALUES["k_arb_rear"]
    m_seat: jax.Array = _PAPER_VALUES["m_seat"]
    k_seat: jax.Array = _PAPER_VALUES["k_seat"]
    c_seat: jax.Array = _PAPER_VALUES["c_seat"]
    m_body: jax.Array = _PAPER_VALUES["m_body"]
    k_body: jax.Array = _PAPER_VALUES["k_body"]
    c_body: jax.Array = _PAPER_VALUES["c_body"]
    m_head: jax.Array = _PAPER_VALUES["m_head"]
    k_head: jax.Array = _PAPER_VALUES["k_head"]
    c_head: jax.Array = _PAPER_VALUES["c_head"]
    l_front: jax.Array = _PAPER_VALUES["l_front"]
    l_rear: jax.Array = _PAPER_VALUES["l_rear"]
    half_track: jax.Array = _PAPER_VALUES["half_track"]
    x_seat: jax.Array = _PAPER_VALUES["x_seat"]
    y_seat: jax.Array = _PAPER_VALUES["y_seat"]
    h_seat: jax.Array = _PAPER_VALUES["h_seat"]
    # Nonlinear parts (issue 15), ride_jax._vehicle.suspension; None = absent. Their values are
    # also read and given by flat keys (bump_stop_gap, ...): see _FlatKey below the class.
    bump_stops: BumpStops | None = None
    rebound_stops: ReboundStops | None = None
    damper_front: DamperTable | None = None
    damper_rear: DamperTable | None = None
    semi_active_control: SemiActiveControl | None = None
    # Issue 16 item 3: extra occupants (their DOFs follow the ten paper DOFs) and the driver's
    # body model (static; "paper" keeps the paper's 10 DOF). See ride_jax._vehicle.occupants.
    occupants: tuple[Occupant, ...] = ()
    tyre_lift_off: bool = dataclasses.field(default=False, metadata={"static": True})
    driver_body: str = dataclasses.field(default="paper", metadata={"static": True})

    def __init__(self, **values: Any) -> None:
        unknown = sorted(set(values) - _INIT_NAMES)
        if unknown:
            raise TypeError(f"Vehicle() got an unexpected keyword argument {unknown[0]!r}")
        if _is_rebuild(values):
            for name, value in values.items():
                object.__setattr__(self, name, value)
        else:
            _build(self, values)

    # -- convenience ------------------------------------------------------------------------------

    def replace(self, **changes: Any) -> Vehicle:
        """Return a copy with some fields changed (validated like the constructor).

        ``changes`` may name flat keys (``bump_stop_gap=0.03`` changes the bump stops' gap) or
        whole parts (``bump_stops=None`` removes them).

        Raises:
            ValueError: for an unknown field name or an invalid value.
        """
        unknown = sorted(set(changes) - _INIT_NAMES)
        if unknown:
            raise ValueError(
                f"unknown vehicle field {unknown[0]!r}; valid fields: {', '.join(FIELD_NAMES)}, "
                f"{', '.join(NONLINEAR_FIELD_NAMES)}, {', '.join(_OCCUPANT_FIELDS)}"
            )
        current = {f: getattr(self, f) for f in _FIELDS_ALL}
        new = object.__new__(Vehicle)
        _build(new, {**current, **changes})  # always checked: changes may be traced arrays
        return new

    def without_occupant(self, name: str) -> Vehicle:
        """This vehicle with the extra occupant ``name`` removed (its DOFs and elements gone).

        Raises:
            ValueError: if there is no such occupant.
        """
        names = [o.name for o in self.occupants]
        if name not in names:
            raise ValueError(
                f"no occupant {name!r}; this vehicle has {', '.join(names) or 'none'} "
                "(the driver is not removable)"
            )
        return self.replace(occupants=tuple(o for o in self.occupants if o.name != name))

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading batch shape (``()`` for a single vehicle)."""
        return tuple(jnp.shape(self.m_sprung))

    @property
    def wheelbase(self) -> jax.Array:
        """Front to rear axle distance, m."""
        return self.l_front + self.l_rear

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (floats, or lists of 4 floats for per-corner fields)."""
        if self.batch_shape:
            raise ValueError(f"to_dict() needs a single vehicle, got a batch of {self.batch_shape}")
        out: dict[str, Any] = {}
        for name in FIELD_NAMES:
            arr = _exact_floats(getattr(self, name))
            out[name] = list(arr) if name in PER_CORNER else arr[0]
        out.update(_nonlinear_to_dict(self))
        if self.driver_body != "paper":
            out["driver_body"] = self.driver_body
        if self.occupants:
            out["occupants"] = [o.to_dict() for o in self.occupants]
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Vehicle):
            return NotImplemented
        return all(
            np.array_equal(np.asarray(getattr(self, n)), np.asarray(getattr(other, n)))
            for n in FIELD_NAMES
        ) and (
            _nonlinear_to_dict(self) == _nonlinear_to_dict(other)
            and self.driver_body == other.driver_body
            and len(self.occupants) == len(other.occupants)
            and all(a == b for a, b in zip(self.occupants, other.occupants, strict=True))
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        if self.batch_shape:
            return f"Vehicle(batch_shape={self.batch_shape})"
        parts = []
        for name, value in self.to_dict().items():
            parts.append(f"{name}={value!r}")
        return "Vehicle(" + ", ".join(parts) + ")"


class _FlatKey:
    """A part's value read by its flat key (``vehicle.bump_stop_gap``: ``bump_stops.gap``, None
    where the part is absent; ``vehicle.semi_active``: the law)."""

    def __init__(self, field: str, attr: str):
        self.field, self.attr = field, attr

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        part = getattr(obj, self.field)
        return None if part is None else getattr(part, self.attr)


for _key, (_field, _attr) in FLAT_KEYS.items():
    setattr(Vehicle, _key, _FlatKey(_field, _attr))
jax.tree_util.register_dataclass(Vehicle)

# Every dataclass field, in leaf order: the linear fields first (code that rebuilds a linear
# vehicle from FIELD_NAMES leaves keeps working), then the parts, the extra occupants (a tuple
# child: no leaves for the paper's car) and the two static fields.
_FIELDS_ALL: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Vehicle))
_OCCUPANT_FIELDS = ("occupants", "driver_body")
_INIT_NAMES: frozenset[str] = frozenset({*_FIELDS_ALL, *FLAT_KEYS})
_DEFAULTS: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(Vehicle)}


def _is_rebuild(values: Mapping[str, Any]) -> bool:
    """True for a call that rebuilds a vehicle from the leaves it holds, stored unchecked.

    ``register_dataclass`` rebuilds a tree by calling ``Vehicle(**every field)`` with whatever
    its leaves now are: tracers, batched or sharded arrays, gradients (which may be negative),
    ``object()`` placeholders, the ints of a ``tree.map``. Those must pass untouched, as the
    hand-written unflatten did. A person's call leaves a field out, names a flat key, or gives a
    Python float or list (also through ``dataclasses.replace``): it is converted and checked.
    :meth:`Vehicle.replace` always checks.
    """
    if len(values) != len(_FIELDS_ALL) or not all(f in values for f in _FIELDS_ALL):
        return False
    if any(given_by_hand(values[name]) for name in FIELD_NAMES):
        return False
    if isinstance(values["occupants"], list):
        return False
    for field in PARTS:
        part = values[field]
        if dataclasses.is_dataclass(part) and any(
            isinstance(getattr(part, f.name), float | list) for f in dataclasses.fields(part)
        ):
            return False
    return True


def _build(v: Vehicle, values: Mapping[str, Any]) -> None:
    """Set ``v``'s fields from a person's values: converted, broadcast and checked."""
    fields = {**_DEFAULTS, **{k: x for k, x in values.items() if k in _DEFAULTS}}
    for name in FIELD_NAMES:
        object.__setattr__(v, name, _as_field(name, fields[name]))
    flat: dict[str, Any] = {}
    for field in PARTS:  # a part given whole, then the flat keys given over it
        flat.update(part_values(field, fields[field]))
    flat.update({k: x for k, x in values.items() if k in FLAT_KEYS})
    for field, part in check_parts(flat).items():
        object.__setattr__(v, field, part)
    lift_off = fields["tyre_lift_off"]
    if not isinstance(lift_off, bool | np.bool_):
        raise ValueError(f"tyre_lift_off must be true or false, got {lift_off!r}")
    object.__setattr__(v, "tyre_lift_off", bool(lift_off))
    object.__setattr__(v, "occupants", fields["occupants"])
    object.__setattr__(v, "driver_body", fields["driver_body"])
    _occupants_post_init(v)


def leaf_names(vehicle: Vehicle) -> list[str]:
    """The flat field name of each of ``vehicle``'s leaves, in leaf order (``k_susp``,
    ``bump_stop_gap``, ...; ``occupants`` for an extra occupant's leaves)."""
    by_attr = {(field, attr): key for key, (field, attr) in FLAT_KEYS.items()}
    names = []
    for path, _ in jax.tree_util.tree_flatten_with_path(vehicle)[0]:
        head = path[0].name
        names.append(by_attr.get((head, path[1].name), head) if head in PARTS else head)
    return names


def paper_vehicle() -> Vehicle:
    """The vehicle of the paper's Tables 1 and 2 (seat 0.1 m forward and right of the CG)."""
    return Vehicle()


def field_info(name: str) -> tuple[str, str]:
    """Return ``(unit, description)`` of a vehicle field."""
    if name in _NONLINEAR_FIELDS:
        unit, _, text = _NONLINEAR_FIELDS[name]
        return unit, text
    unit, _, _, text = _FIELDS[name]
    return unit, text


def vehicle_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> Vehicle:
    """Build a vehicle from field values; missing fields take the paper's value.

    Raises:
        ValueError: naming ``source`` for an unknown field or an invalid value.
    """
    data = dict(data)
    values = _nonlinear_from_mapping(data, source)  # pops the nonlinear entries
    if "driver_body" in data:
        body = data.pop("driver_body")
        if not isinstance(body, str) or body not in BODY_MODELS:
            raise ValueError(
                f"driver_body in {source} must be one of {', '.join(BODY_MODELS)}, got {body!r}"
            )
        values["driver_body"] = body
    if "occupants" in data:
        occupants = data.pop("occupants")
        if not isinstance(occupants, list):
            raise ValueError(
                f"occupants in {source} must be a list of tables ([[occupants]] in TOML), got "
                f"{occupants!r}"
            )
        values["occupants"] = tuple(
            occupant_from_mapping(o, source=f"{source}, occupants[{i}]")
            for i, o in enumerate(occupants)
        )
    unknown = sorted(set(data) - set(FIELD_NAMES))
    if unknown:
        raise ValueError(
            f"unknown vehicle field {unknown[0]!r} in {source}; valid fields: "
            f"{', '.join(FIELD_NAMES)}, {', '.join(NONLINEAR_FIELD_NAMES)}"
        )
    for name, value in data.items():
        if isinstance(value, bool) or not (
            isinstance(value, int | float)
            or (
                isinstance(value, list)
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            )
        ):
            raise ValueError(
                f"{name} in {source} must be a number or a list of numbers, got {value!r}"
            )
        if isinstance(value, list) and (name not in PER_CORNER or len(value) not in (1, 4)):
            allowed = "1 or 4 values" if name in PER_CORNER else "a single number"
            raise ValueError(f"{name} in {source} takes {allowed}, got {len(value)} values")
        values[name] = value
    try:
        return Vehicle(**values)
    except ValueError as err:
        raise ValueError(f"{err} (in {source})") from None


def _exact_floats(value) -> list[float]:
    """Python floats of ``value``; a float32 value becomes the shortest decimal that rounds to it.

    Without ``jax_enable_x64`` a vehicle holds float32, so ``7.7`` kg is stored as
    7.699999809265137; writing that to a file would change the design. The shortest float32
    digits ("7.7") are exactly what the user gave whenever it had at most ~7 significant digits.
    """
    arr = np.asarray(value)
    if arr.dtype == np.float32:
        return [float(str(v)) for v in arr.ravel()]  # str: shortest round-trip digits
    return [float(v) for v in np.asarray(arr, dtype=float).ravel()]


def load_vehicle(path: str | os.PathLike) -> Vehicle:
    """Load a vehicle from a ``.toml`` or ``.json`` file written by :func:`save_vehicle`.

    Fields not in the file take the paper's value. Per-corner fields take a number or a list of 4.

    Raises:
        ValueError: if the file is missing, does not parse, or holds an unknown or invalid field.
    """
    path = Path(path)
    data = read_toml_or_json(path, what="vehicle file")
    if not isinstance(data, dict):
        raise ValueError(f"vehicle file {str(path)!r} must hold a table of fields")
    if "vehicle" in data:  # an optional [vehicle] table holds every field, or none does
        outside = sorted(k for k in data if k != "vehicle")
        if outside:
            raise ValueError(
                f"vehicle file {str(path)!r}: {', '.join(outside)} outside the [vehicle] table; "
                "put every field inside [vehicle], or drop the table"
            )
        if not isinstance(data["vehicle"], dict):
            raise ValueError(f"vehicle file {str(path)!r}: 'vehicle' must be a table of fields")
        data = data["vehicle"]
    if not data:
        import warnings

        warnings.warn(
            f"vehicle file {str(path)!r} holds no fields: using the paper's vehicle",
            UserWarning,
            stacklevel=2,
        )
    return vehicle_from_mapping(dict(data), source=str(path))


_TOML_HEADER = (
    "# ride_jax vehicle (SI units). Corners: front left, front right, rear right, rear left."
)
_TOML_COMMENTED = frozenset({*FIELD_NAMES, *NONLINEAR_FIELD_NAMES})


def save_vehicle(vehicle: Vehicle, path: str | os.PathLike) -> None:
    """Write a single vehicle to ``.toml`` or ``.json`` (atomically); it loads back equal."""
    path = Path(path)
    data = vehicle.to_dict()
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = json.dumps(data, indent=2) + "\n"
    elif suffix == ".toml":
        comments = {n: "{}; {}".format(*field_info(n)) for n in data if n in _TOML_COMMENTED}
        comments["driver_body"] = ", ".join(BODY_MODELS)
        text = to_toml(data, header=_TOML_HEADER, comments=comments)
    else:
        raise ValueError(f"vehicle file {str(path)!r} must end in .toml or .json")
    write_text_atomic(path, text)


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse ``NAME=VALUE`` (VALUE a number, or 4 comma-separated numbers for a per-corner field).

    Raises:
        ValueError: naming the field, the value and what is allowed.
    """
    if "=" not in text:
        raise ValueError(f"--set takes NAME=VALUE, got {text!r}")
    name, _, raw = text.partition("=")
    name = name.strip()
    if name in _NONLINEAR_FIELDS:
        return name, _nonlinear_assignment(name, raw)
    if name not in _FIELDS:
        raise ValueError(
            f"unknown vehicle field {name!r} in --set; valid fields: {', '.join(FIELD_NAMES)}, "
            f"{', '.join(NONLINEAR_FIELD_NAMES)}"
        )
    parts = [p.strip() for p in raw.split(",")]
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{name} must be a number, got {raw!r}") from None
    if len(numbers) == 1:
        return name, numbers[0]
    if name in PER_CORNER and len(numbers) == 4:
        return name, numbers
    allowed = "1 or 4 comma-separated values" if name in PER_CORNER else "a single number"
    raise ValueError(f"{name} takes {allowed}, got {len(numbers)} values: {raw!r}")
