"""The vehicle's optional nonlinear suspension parts, each a small PyTree (issue 15, issue 38).

A :class:`~ride_jax.Vehicle` without any of them is the paper's linear model. Each part is a
frozen dataclass registered with :func:`jax.tree_util.register_dataclass` (array fields are
leaves, the semi-active law is static), carried by the vehicle in its own field:

- ``bump_stops``: :class:`BumpStops` ``(gap, k)``, per corner: a spring of ``k`` N/m beyond
  ``gap`` m of suspension compression from static equilibrium (``inf``: never touches);
- ``rebound_stops``: :class:`ReboundStops` ``(gap, k)``, the same in extension;
- ``damper_front``, ``damper_rear``: :class:`DamperTable` ``(velocity, force)``, a
  piecewise-linear force-velocity curve replacing ``c_susp`` on that axle;
- ``semi_active_control``: :class:`SemiActiveControl`, a skyhook, groundhook or hybrid law
  between ``c_min`` and ``c_max``, replacing ``c_susp`` on all four corners.

Tyre lift-off is a static flag of the vehicle itself (``tyre_lift_off``).

Files, ``--set`` and the vehicle's keyword arguments name the parts' values with flat keys
(``bump_stop_gap``, ``damper_front_force``, ``c_sky``, ``semi_active``, see
:data:`FLAT_KEYS`); :func:`check_parts` turns such values into checked parts. A part built by
hand holds what it is given: :class:`~ride_jax.Vehicle` converts and checks it on the way in.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete

__all__ = [
    "BumpStops",
    "ReboundStops",
    "DamperTable",
    "SemiActiveControl",
    "SEMI_ACTIVE_LAWS",
    "PARTS",
    "FLAT_KEYS",
    "check_parts",
    "part_values",
]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False)
class BumpStops:
    """Bump stops, per corner: ``k`` N/m beyond ``gap`` m of compression from static
    equilibrium (``gap`` may be ``inf``: no contact). Flat keys ``bump_stop_gap``,
    ``bump_stop_k``."""

    gap: jax.Array
    k: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False)
class ReboundStops:
    """Rebound stops, per corner: ``k`` N/m beyond ``gap`` m of extension from static
    equilibrium. Flat keys ``rebound_stop_gap``, ``rebound_stop_k``."""

    gap: jax.Array
    k: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False)
class DamperTable:
    """A piecewise-linear damper curve of one axle: ``force`` (N, tension +: rebound) at
    ``velocity`` (m/s of suspension extension), strictly increasing velocity, non-decreasing
    force through (0, 0), extrapolated linearly. Flat keys ``damper_front_velocity``,
    ``damper_front_force`` (``damper_rear_...``)."""

    velocity: jax.Array
    force: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class SemiActiveControl:
    """A semi-active damper law on all four corners (N s/m, per corner).

    ``law`` (static): ``"skyhook"`` (gain ``c_sky`` on the body-corner velocity),
    ``"groundhook"`` (``c_ground`` on the wheel velocity) or ``"hybrid"`` (both); the force is
    clipped to what a damper of coefficient in ``[c_min, c_max]`` gives at the present rate.
    Flat keys ``semi_active`` (the law), ``c_sky``, ``c_ground``, ``c_min``, ``c_max``.
    """

    law: str = dataclasses.field(metadata={"static": True})
    c_sky: jax.Array | None = None
    c_ground: jax.Array | None = None
    c_min: jax.Array
    c_max: jax.Array


# Field of the vehicle -> the part's type, in the vehicle's leaf order.
PARTS: dict[str, type] = {
    "bump_stops": BumpStops,
    "rebound_stops": ReboundStops,
    "damper_front": DamperTable,
    "damper_rear": DamperTable,
    "semi_active_control": SemiActiveControl,
}
# Flat key (files, --set, keyword arguments) -> (vehicle field, attribute of the part): each
# part's fields under its prefix, in the part's field order, and the semi-active law last.
_PREFIXES = {
    "bump_stops": "bump_stop_",
    "rebound_stops": "rebound_stop_",
    "damper_front": "damper_front_",
    "damper_rear": "damper_rear_",
    "semi_active_control": "",
}
FLAT_KEYS: dict[str, tuple[str, str]] = {
    prefix + f.name: (field, f.name)
    for field, prefix in _PREFIXES.items()
    for f in dataclasses.fields(PARTS[field])
    if f.name != "law"
} | {"semi_active": ("semi_active_control", "law")}


def _stop_fields(stop: str, motion: str) -> dict[str, tuple[str, str, str]]:
    """A stop's two flat keys: its gap in ``motion`` from static equilibrium, its stiffness."""
    return {
        f"{stop}_stop_gap": (
            "m",
            "corner",
            f"suspension {motion} from static equilibrium to {stop}-stop contact",
        ),
        f"{stop}_stop_k": ("N/m", "corner", f"{stop}-stop stiffness beyond its gap"),
    }


def _table_fields(axle: str) -> dict[str, tuple[str, str, str]]:
    """An axle's damper table: its velocities and forces."""
    what = f"{axle} damper table:"
    return {
        f"damper_{axle}_velocity": (
            "m/s",
            "table",
            f"{what} suspension extension velocity (rebound +)",
        ),
        f"damper_{axle}_force": (
            "N",
            "table",
            f"{what} force (tension +, rebound), replaces c_susp",
        ),
    }


# The semi-active gains, N s/m per corner (kind "gain").
_GAIN_TEXT = {
    "c_sky": "semi-active skyhook gain on the body-corner velocity",
    "c_ground": "semi-active groundhook gain on the wheel velocity",
    "c_min": "semi-active damper: least damping coefficient",
    "c_max": "semi-active damper: greatest damping coefficient",
}
# name -> (unit, kind, description). Kinds: "corner" (1 or 4 values, >= 0), "table" (a piecewise-
# linear damper table, >= 2 points), "gain" (per corner, >= 0), "bool", "law".
NONLINEAR_FIELDS: dict[str, tuple[str, str, str]] = {
    **_stop_fields("bump", "compression"),
    **_stop_fields("rebound", "extension"),
    **_table_fields("front"),
    **_table_fields("rear"),
    **{gain: ("N s/m", "gain", text) for gain, text in _GAIN_TEXT.items()},
    "tyre_lift_off": ("", "bool", "true: the tyre cannot pull (total tyre load >= 0)"),
    "semi_active": ("", "law", "semi-active damping law: skyhook, groundhook or hybrid"),
}
NONLINEAR_ARRAYS: tuple[str, ...] = tuple(
    n for n, spec in NONLINEAR_FIELDS.items() if spec[1] in ("corner", "table", "gain")
)
SEMI_ACTIVE_LAWS: tuple[str, ...] = ("skyhook", "groundhook", "hybrid")
_LAW_GAINS = {"skyhook": ("c_sky",), "groundhook": ("c_ground",), "hybrid": ("c_sky", "c_ground")}
_GAINS = tuple(_GAIN_TEXT)
_PAIRS = (("bump_stop_gap", "bump_stop_k"), ("rebound_stop_gap", "rebound_stop_k"))
_TABLES = (
    ("damper_front_velocity", "damper_front_force"),
    ("damper_rear_velocity", "damper_rear_force"),
)


def part_values(field: str, part: Any) -> dict[str, Any]:
    """The flat keys of one vehicle part and their values (nothing for an absent part).

    Raises:
        ValueError: if ``part`` is neither None nor the field's part type.
    """
    if part is None:
        return {}
    kind = PARTS[field]
    if not isinstance(part, kind):
        raise ValueError(f"{field} must be a {kind.__name__} or None, got {part!r}")
    return {flat: getattr(part, attr) for flat, (f, attr) in FLAT_KEYS.items() if f == field}


def _nonlinear_array(name: str, value: Any) -> jax.Array:
    """Convert and (when concrete) validate one nonlinear array field."""
    unit, kind, _ = NONLINEAR_FIELDS[name]
    if isinstance(value, str | bytes | bool):
        raise ValueError(f"{name} must be a number or a list of numbers, got {value!r}")
    try:
        arr = jnp.asarray(value, dtype=jnp.result_type(float))
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number or a list of numbers, got {value!r}") from err
    if kind in ("corner", "gain"):
        if arr.ndim == 0 or arr.shape[-1] == 1:
            arr = jnp.broadcast_to(arr[..., None] if arr.ndim == 0 else arr, (*arr.shape[:-1], 4))
        elif arr.shape[-1] != 4:
            raise ValueError(
                f"{name} is per corner: give 1 or 4 values, got {arr.shape[-1]} values"
            )
    elif arr.ndim == 0:
        raise ValueError(f"{name} is a table: give a list of at least 2 numbers, got {value!r}")
    if is_concrete(arr):
        a = np.asarray(arr, dtype=float)
        if np.any(np.isnan(a)):
            raise ValueError(f"{name} must not contain NaN, got {a.tolist()!r}")
        if kind == "table":
            if a.shape[-1] < 2:
                raise ValueError(f"{name} needs at least 2 points, got {a.shape[-1]}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite, got {a.tolist()!r}")
        else:
            # A gap may be inf (no contact); stiffnesses and gains must be finite.
            bad = ~(a >= 0) | (~np.isfinite(a) if not name.endswith("_gap") else False)
            if np.any(bad):
                raise ValueError(
                    f"{name} must be >= 0 {unit} and finite (a gap may be inf), got "
                    f"{float(a[bad].ravel()[0])!r}"
                )
    return arr


def _check_table(values: Mapping[str, Any], vel_name: str, force_name: str) -> None:
    """A damper table: equal lengths, velocity strictly increasing, force non-decreasing, F(0)=0."""
    vel, force = values[vel_name], values[force_name]
    if (vel is None) != (force is None):
        given, missing = (vel_name, force_name) if force is None else (force_name, vel_name)
        raise ValueError(f"{given} needs {missing} (a damper table has both)")
    if vel is None:
        return
    if vel.shape[-1] != force.shape[-1]:
        raise ValueError(
            f"{force_name} must have as many points as {vel_name}: {force.shape[-1]} vs "
            f"{vel.shape[-1]}"
        )
    if not (is_concrete(vel) and is_concrete(force)):
        return
    a, f = np.asarray(vel, dtype=float), np.asarray(force, dtype=float)
    if not np.all(np.diff(a, axis=-1) > 0):
        raise ValueError(f"{vel_name} must be strictly increasing, got {a.tolist()!r}")
    if not np.all(np.diff(f, axis=-1) >= 0):
        raise ValueError(
            f"{force_name} must be non-decreasing (a damper dissipates), got {f.tolist()!r}"
        )
    at_zero = np.array(
        [
            np.interp(0.0, ai, fi) if ai[0] <= 0 <= ai[-1] else np.nan
            for ai, fi in zip(a.reshape(-1, a.shape[-1]), f.reshape(-1, f.shape[-1]), strict=True)
        ]
    )
    scale = np.max(np.abs(f))
    if np.any(np.isnan(at_zero)) or np.any(np.abs(at_zero) > 1e-9 * scale):
        raise ValueError(
            f"{vel_name} must include 0 m/s and {force_name} be 0 N there (the damper is at rest "
            "in static equilibrium)"
        )


def _check_semi_active(v: Mapping[str, Any]) -> None:
    """The law and its gains: each gain the law uses, none it does not, c_min <= c_max."""
    law = v["semi_active"]
    if law is None:
        given = [g for g in _GAINS if v[g] is not None]
        if given:
            raise ValueError(f"{given[0]} needs semi_active (one of {', '.join(SEMI_ACTIVE_LAWS)})")
        return
    if law not in SEMI_ACTIVE_LAWS:
        raise ValueError(f"semi_active must be one of {', '.join(SEMI_ACTIVE_LAWS)}, got {law!r}")
    need = (*_LAW_GAINS[law], "c_min", "c_max")
    for g in need:
        if v[g] is None:
            raise ValueError(f"semi_active={law!r} needs {g} (N s/m)")
    for g in set(_GAINS) - set(need):
        if v[g] is not None:
            raise ValueError(f"{g} is not used by semi_active={law!r}; leave it out")
    if any(v[t[0]] is not None for t in _TABLES):
        raise ValueError(
            "semi_active replaces the dampers: give no damper_*_velocity tables with it"
        )
    lo, hi = v["c_min"], v["c_max"]
    if is_concrete(lo) and is_concrete(hi) and np.any(np.asarray(lo) > np.asarray(hi)):
        raise ValueError(
            f"c_min must be <= c_max N s/m, got c_min={np.asarray(lo).tolist()!r}, "
            f"c_max={np.asarray(hi).tolist()!r}"
        )


def check_parts(values: Mapping[str, Any]) -> dict[str, Any]:
    """Checked parts from flat values (a missing or None key: absent), by vehicle field.

    Arrays are converted (a per-corner scalar to 4 values) and, when concrete, checked; a stop
    needs its gap and stiffness, a damper table its velocities and forces, a semi-active law
    its gains.

    Raises:
        ValueError: naming the flat key, its value and what is allowed.
    """
    v = {name: values.get(name) for name in FLAT_KEYS}
    for name in NONLINEAR_ARRAYS:
        if v[name] is not None:
            v[name] = _nonlinear_array(name, v[name])
    for gap, k in _PAIRS:
        if (v[gap] is None) != (v[k] is None):
            given, missing = (gap, k) if v[k] is None else (k, gap)
            raise ValueError(f"{given} needs {missing} (a stop has a gap and a stiffness)")
    for vel, force in _TABLES:
        _check_table(v, vel, force)
    _check_semi_active(v)
    parts: dict[str, Any] = {field: None for field in PARTS}
    if v["bump_stop_gap"] is not None:
        parts["bump_stops"] = BumpStops(v["bump_stop_gap"], v["bump_stop_k"])
    if v["rebound_stop_gap"] is not None:
        parts["rebound_stops"] = ReboundStops(v["rebound_stop_gap"], v["rebound_stop_k"])
    for axle in ("front", "rear"):
        if v[f"damper_{axle}_velocity"] is not None:
            table = DamperTable(v[f"damper_{axle}_velocity"], v[f"damper_{axle}_force"])
            parts[f"damper_{axle}"] = table
    if v["semi_active"] is not None:
        parts["semi_active_control"] = SemiActiveControl(
            law=v["semi_active"], **{g: v[g] for g in _GAINS}
        )
    return parts
