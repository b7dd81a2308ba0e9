"""Extra occupants (passenger, rear seats) and the seated-human body models they can carry.

The paper's car has one occupant, the driver, in the :class:`~ride_jax.Vehicle` fields (``m_seat``
... ``c_head``, ``x_seat``, ``y_seat``, ``h_seat``): that car stays exactly the paper's 10 DOF.
``Vehicle.occupants`` adds further occupants, each an :class:`Occupant`: a seat mass on a spring
and damper to its attachment point on the body, and a body chain on the seat. Their DOFs follow
the ten paper DOFs (docs/model.md, "Extra occupants").

A body model is a series chain of masses from the head down to the segment that sits on the seat
pan; element ``i`` joins segment ``i`` to segment ``i + 1`` (the last one to the seat mass):

- ``"paper"``: the paper's lightly damped chain, head 5.5 kg and body 63 kg on 13 kN/m springs
  with 50 N s/m dampers (Table 1).
- ``"boileau-rakheja"``: the four-mass model of Boileau & Rakheja (1998), "Whole-body vertical
  biodynamic response characteristics of the seated vehicle driver: measurement and model
  development", Int. J. Industrial Ergonomics 22, 449-472: head-neck 5.31 kg, chest and upper
  torso 28.49 kg, lower torso 8.62 kg, thighs and pelvis 12.78 kg, joined by 310 / 183 / 162.8 /
  90 kN/m and 400 / 4750 / 4585 / 2064 N s/m (head to upper torso, ..., pelvis to seat pan),
  fitted to the driving-point apparent mass and seat-to-head transmissibility of seated drivers
  (the quantities of ISO 5982). The values are those quoted for the model in the secondary
  literature; the primary paper was not at hand to check them digit by digit. The chain's static
  apparent mass is the 55.2 kg on the seat (the legs' and feet's share of the body weight rests on
  the floor) and its apparent-mass peak lies near 4.6 Hz, inside the 4-5 Hz primary resonance
  measured on seated people (``tests/test_occupants.py`` checks both from the chain equations).

Names: an occupant's name (``"passenger"``, ``"rear_left"``) suffixes its DOFs, elements, channels
and mode labels with ``@name`` (``seat_acc@passenger``); the driver keeps the paper's names.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import as_jax_arrays, check_rule, float_array, holds, is_concrete

__all__ = [
    "BODY_MODELS",
    "BodyModel",
    "Occupant",
    "OCCUPANT_CHANNELS",
    "occupant_from_mapping",
    "occupant_is_valid",
]


@dataclasses.dataclass(frozen=True)
class BodyModel:
    """A seated-human body model: a series chain of masses, head first (static description).

    Attributes:
        name: the model's name (``Occupant.body``, ``Vehicle.driver_body``).
        segments: segment names from the head down to the one on the seat pan.
        mass: kg per segment.
        stiffness: N/m of element ``i``: segment ``i`` to ``i + 1``, the last to the seat mass.
        damping: N s/m of the same elements.
        source: where the values come from.
    """

    name: str
    segments: tuple[str, ...]
    mass: tuple[float, ...]
    stiffness: tuple[float, ...]
    damping: tuple[float, ...]
    source: str


BODY_MODELS: dict[str, BodyModel] = {
    "paper": BodyModel(
        "paper",
        ("head", "body"),
        (5.5, 63.0),
        (13000.0, 13000.0),
        (50.0, 50.0),
        "the validation paper, Table 1 (the driver chain)",
    ),
    "boileau-rakheja": BodyModel(
        "boileau-rakheja",
        ("head", "upper_torso", "lower_torso", "pelvis"),
        (5.31, 28.49, 8.62, 12.78),
        (310000.0, 183000.0, 162800.0, 90000.0),
        (400.0, 4750.0, 4585.0, 2064.0),
        "Boileau & Rakheja (1998), Int. J. Ind. Ergon. 22:449-472, four-mass model",
    ),
}

# Channels of every extra occupant, in this order, each suffixed "@name" (units as the driver's
# channels of the same base name in ride_jax.CHANNELS). body_acc and z_body are the segment on
# the seat pan (the paper's "body", Boileau-Rakheja's pelvis).
OCCUPANT_CHANNELS: tuple[str, ...] = (
    "head_acc",
    "body_acc",
    "seat_acc",
    "floor_acc",
    "seat_acc_x",
    "seat_acc_y",
    "z_head",
    "z_body",
    "z_seat",
)

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
# name -> (unit, rule, description); chain fields hold one value per segment of the body model.
_FIELDS: dict[str, tuple[str, str, str]] = {
    "x": ("m", "real", "seat attachment, longitudinal, positive forward of the CG"),
    "y": ("m", "real", "seat attachment, lateral, positive to the right of the CG"),
    "h": ("m", "real", "seat surface height above the sprung-mass CG"),
    "m_seat": ("kg", "pos", "seat mass"),
    "k_seat": ("N/m", "pos", "seat stiffness, body to seat"),
    "c_seat": ("N s/m", "nonneg", "seat damping, body to seat"),
    "m_body": ("kg", "pos", "mass of each body segment, head first"),
    "k_body": ("N/m", "pos", "stiffness below each body segment, head first"),
    "c_body": ("N s/m", "nonneg", "damping below each body segment, head first"),
}
_CHAIN_FIELDS = ("m_body", "k_body", "c_body")
_LEAVES: tuple[str, ...] = tuple(_FIELDS)
# The paper's seat (Table 1), the default of every extra seat.
_SEAT_DEFAULTS = {"h": 0.0, "m_seat": 7.7, "k_seat": 13000.0, "c_seat": 50.0}


def given_by_hand(value: Any) -> bool:
    """True for a value only a person writes (a Python float or list, or None for a default),
    never a leaf JAX puts back when it rebuilds a tree: those are arrays, tracers, placeholders
    or what a ``tree.map`` returned. It tells a constructor call that must be checked from a
    rebuild that must pass untouched (``jax.tree_util.register_dataclass`` calls the class)."""
    return value is None or isinstance(value, float | list)


def check_body_model(name: Any, field: str = "body") -> str:
    """The body model name, or a ValueError naming ``field``, the value and the valid names."""
    if not isinstance(name, str) or name not in BODY_MODELS:
        raise ValueError(f"{field} must be one of {', '.join(BODY_MODELS)}, got {name!r}")
    return name


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class Occupant:
    """One extra occupant: a seat on the body and a seated-human body chain on it (SI units).

    Construct with keywords; ``name``, ``x`` and ``y`` are required, the seat defaults to the
    paper's (7.7 kg, 13 kN/m, 50 N s/m), the body chain to the chosen ``body`` model's values.

    Arguments:
        name: ``@name`` suffix of this occupant's DOFs, channels and modes (letters, digits, ``_``,
            ``-``; starts with a letter; not ``driver``). Static.
        x: seat attachment point, m, positive forward of the sprung-mass CG (as ``x_seat``).
        y: seat attachment point, m, positive to the right of the CG (as ``y_seat``).
        h: seat surface height above the CG, m (as ``h_seat``; sets ``seat_acc_x@name``,
            ``seat_acc_y@name``). Default 0.
        m_seat: seat mass, kg (> 0). k_seat: N/m (> 0), c_seat: N s/m (>= 0), body to seat.
        body: body model, a key of :data:`BODY_MODELS` (static): ``"paper"`` (default) or
            ``"boileau-rakheja"``.
        m_body: kg per segment, head first (``len(BODY_MODELS[body].segments)`` values).
        k_body: N/m of the element below each segment (the last one joins the seat mass).
        c_body: N s/m of the same elements.

    Raises:
        ValueError: naming the field, the value and the valid range.
    """

    name: str = dataclasses.field(metadata={"static": True})
    x: jax.Array
    y: jax.Array
    h: jax.Array = _SEAT_DEFAULTS["h"]
    m_seat: jax.Array = _SEAT_DEFAULTS["m_seat"]
    k_seat: jax.Array = _SEAT_DEFAULTS["k_seat"]
    c_seat: jax.Array = _SEAT_DEFAULTS["c_seat"]
    body: str = dataclasses.field(default="paper", metadata={"static": True})
    m_body: jax.Array | None = None
    k_body: jax.Array | None = None
    c_body: jax.Array | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.name) or self.name == "driver":
            raise ValueError(
                "occupant name must start with a letter and hold only letters, digits, _ and - "
                f"(not 'driver', the Vehicle's own occupant), got {self.name!r}"
            )
        check_body_model(self.body, f"body of occupant {self.name!r}")
        # A person's call gives a float, a list or a default; JAX's rebuild of the tree (with
        # tracers, gradients, placeholders) passes untouched, as Vehicle's (given_by_hand).
        if any(given_by_hand(getattr(self, field)) for field in _LEAVES):
            self._convert()

    def _convert(self) -> None:
        """Convert and check every field; a chain field left None takes the body model's."""
        model = BODY_MODELS[self.body]
        defaults = dict(
            zip(_CHAIN_FIELDS, (model.mass, model.stiffness, model.damping), strict=True)
        )
        for field in _LEAVES:
            value = getattr(self, field)
            if value is None:
                value = defaults[field]
            object.__setattr__(self, field, self._as_leaf(field, value, len(model.segments)))

    def _as_leaf(self, field: str, value: Any, n_seg: int) -> jax.Array:
        where = f"{field} of occupant {self.name!r}"
        if isinstance(value, str | bytes | bool):
            raise ValueError(f"{where} must be a number, got {value!r}")
        try:
            arr = float_array(value)  # numpy for a concrete value, until the transfer at the end
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where} must be a number, got {value!r}") from err
        unit, rule, _ = _FIELDS[field]
        if field in _CHAIN_FIELDS and (arr.ndim == 0 or arr.shape[-1] != n_seg):
            raise ValueError(
                f"{where} takes {n_seg} values (one per segment of the {self.body!r} body: "
                f"{', '.join(BODY_MODELS[self.body].segments)}), got {np.shape(value)}"
            )
        if isinstance(arr, np.ndarray):
            check_rule(where, arr, rule, unit)
            return as_jax_arrays(arr)
        return arr

    @property
    def segments(self) -> tuple[str, ...]:
        """Body segment names, head first (static)."""
        return BODY_MODELS[self.body].segments

    def broadcast_to(self, shape: tuple[int, ...]) -> Occupant:
        """This occupant with every field broadcast to the batch ``shape`` (chain fields keep
        their trailing segment axis)."""
        leaves = [
            jnp.broadcast_to(
                getattr(self, f), (*shape, *((len(self.segments),) if f in _CHAIN_FIELDS else ()))
            )
            for f in _LEAVES
        ]
        return jax.tree.unflatten(jax.tree.structure(self), leaves)

    def replace(self, **changes: Any) -> Occupant:
        """A copy with some fields changed (validated like the constructor).

        Raises:
            ValueError: for an unknown field or an invalid value.
        """
        unknown = sorted(set(changes) - {"name", "body", *_LEAVES})
        if unknown:
            raise ValueError(
                f"unknown occupant field {unknown[0]!r}; valid: name, body, {', '.join(_LEAVES)}"
            )
        if "body" in changes and changes["body"] != self.body:
            # A new body model takes its own chain values unless given.
            changes = {**{f: None for f in _CHAIN_FIELDS}, **changes}
        values = {f: getattr(self, f) for f in ("name", "body", *_LEAVES)}
        occupant = Occupant(**{**values, **changes})
        occupant._convert()  # always checked: the changes may be arrays, even traced ones
        return occupant

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (floats; lists for the chain fields), for files."""
        out: dict[str, Any] = {"name": self.name, "body": self.body}
        for field in _LEAVES:
            arr = np.asarray(getattr(self, field))
            if arr.dtype == np.float32:  # shortest digits, as Vehicle.to_dict
                vals = [float(str(v)) for v in arr.ravel()]
            else:
                vals = [float(v) for v in np.asarray(arr, dtype=float).ravel()]
            out[field] = vals if field in _CHAIN_FIELDS else vals[0]
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Occupant):
            return NotImplemented
        return (self.name, self.body) == (other.name, other.body) and all(
            np.array_equal(np.asarray(getattr(self, f)), np.asarray(getattr(other, f)))
            for f in _LEAVES
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        if jnp.ndim(self.x):
            return (
                f"Occupant(name={self.name!r}, body={self.body!r}, batch_shape={jnp.shape(self.x)})"
            )
        return "Occupant(" + ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items()) + ")"


def occupant_is_valid(o: Occupant) -> jax.Array:
    """Traceable validity of an occupant (batch shape of its scalar fields): every field's rule.
    jnp, as :func:`ride_jax._vehicle.vehicle.is_valid` (the compiled model's NaN mask)."""
    ok = jnp.asarray(True)
    for field in _LEAVES:
        good = holds(getattr(o, field), _FIELDS[field][1])
        ok = ok & (jnp.all(good, axis=-1) if field in _CHAIN_FIELDS else good)
    return ok


def check_occupant_fields(o: Occupant) -> None:
    """Raise the constructor's ValueError for a concrete invalid field (e.g. after tree.map)."""
    for field in _LEAVES:
        value = getattr(o, field)
        if is_concrete(value):
            unit, rule, _ = _FIELDS[field]
            check_rule(f"{field} of occupant {o.name!r}", value, rule, unit)


def occupant_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> Occupant:
    """Build an occupant from a file's table (``[[occupants]]``); missing seat fields default.

    Raises:
        ValueError: naming ``source``, the field and the value, for an unknown or invalid entry.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"each occupant in {source} must be a table of fields, got {data!r}")
    data = dict(data)
    unknown = sorted(set(data) - {"name", "body", *_LEAVES})
    if unknown:
        raise ValueError(
            f"unknown occupant field {unknown[0]!r} in {source}; valid: name, body, "
            f"{', '.join(_LEAVES)}"
        )
    for required in ("name", "x", "y"):
        if required not in data:
            raise ValueError(f"an occupant in {source} needs {required!r}")
    for field, value in data.items():
        if field in ("name", "body"):
            continue
        items = value if isinstance(value, list) else [value]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in items) or (
            isinstance(value, list) and field not in _CHAIN_FIELDS
        ):
            kind = "a list of numbers" if field in _CHAIN_FIELDS else "a number"
            raise ValueError(
                f"{field} of occupant {data.get('name')!r} in {source} must be {kind}, "
                f"got {value!r}"
            )
    try:
        return Occupant(**data)
    except ValueError as err:
        raise ValueError(f"{err} (in {source})") from None


def field_info(field: str) -> tuple[str, str]:
    """``(unit, description)`` of an occupant field."""
    unit, _, text = _FIELDS[field]
    return unit, text
