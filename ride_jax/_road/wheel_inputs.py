"""Road displacement under the four wheels as functions of time: the time-domain model's input.

Each road kind says how it is driven (:meth:`~ride_jax._road.base.Road.corner_heights`); this
module is the door the time-domain models go through: check the key and the road's length,
realise a random road once (:meth:`~ride_jax._road.base.Road.realise`: an ISO 8608 road becomes
one profile in space, :mod:`ride_jax._road.iso8608`), and sample the heights.

Positions along the road: at ``t = 0`` the rear wheels stand at ``x = 0`` and the front wheels at
``x = wheelbase`` for the random and measured roads (so the whole car stands on the profile from
the start), and the event of an :class:`~ride_jax._road.roads.EventRoad` starts ``position`` metres
ahead of the front wheels. Each wheel travels at ``speed``; the rear wheels see the front wheels'
track ``wheelbase / speed`` seconds later. Corner order: 1 front left, 2 front right, 3 rear right,
4 rear left; the left track feeds corners 1 and 4, the right track corners 2 and 3.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .._vehicle.vehicle import Vehicle
from .base import Road, is_road
from .iso8608 import (  # noqa: F401  (this module's historical names)
    PeriodicProfile,
    ProfileGrid,
    iso8608_profile,
    line_amplitudes,
    profile_grid,
)
from .roads import for_vehicle

__all__ = ["wheel_inputs", "iso8608_profile", "ProfileGrid", "line_amplitudes"]


def _check_road(road) -> None:
    if not is_road(road):
        raise ValueError(
            "road must be a ride_jax.Road (SineRoad, ISO8608Road, EventRoad, ProfileRoad, "
            f"CRGRoad or a subclass of Road), got {road!r}"
        )


def check_key(road: Road, key) -> None:
    """Raise ValueError for something that is not a road, or a random road without a key."""
    _check_road(road)
    road.check_key(key)


def check_road_covers(road: Road, wheelbase, speed, t_end) -> None:
    """Raise ValueError if a measured road is shorter than the run (concrete values only)."""
    road.check_covers(wheelbase, speed, t_end)


def road_grid(road: Road, wheelbase, speed, t_end: float, dt: float):
    """Static grid of a random road's realisation for a run to ``t_end`` (None for others)."""
    return road.realisation_grid()


def prepare_road(road: Road, key: jax.Array | None, grid) -> Road:
    """Realise a random road once: an ISO 8608 road becomes its profile on ``grid``."""
    return road.realise(key, grid)


def _wheel_inputs(road: Road, wheelbase: jax.Array, speed: jax.Array, t: jax.Array) -> jax.Array:
    """Traceable core of :func:`wheel_inputs` for a prepared road (see :func:`prepare_road`).

    ``wheelbase`` and ``t`` broadcast against each other; the result has their broadcast shape
    plus a trailing axis of 4 wheels. Before ``t = 0`` every wheel's input is held at its
    ``t = 0`` value.
    """
    return road.wheel_heights(wheelbase, speed, t)


def wheel_inputs(
    road: Road, vehicle: Vehicle, *, speed: float, t: jax.Array, key: jax.Array | None = None
) -> jax.Array:
    """Road displacement under each wheel at times ``t``.

    Arguments:
        road: a :class:`~ride_jax.Road`: :class:`SineRoad`, :class:`ISO8608Road`,
            :class:`EventRoad`, :class:`ProfileRoad`, :class:`CRGRoad` or a subclass of its own.
        vehicle: a single :class:`Vehicle` (its wheelbase sets the rear-wheel delay).
        speed: forward speed, m/s (> 0).
        t: times (n,), s, >= 0 and increasing.
        key: JAX PRNG key, required for an ISO 8608 road.

    Returns:
        (n, 4) road heights, m, corners 1 front left, 2 front right, 3 rear right, 4 rear left.

    Raises:
        ValueError: for speed <= 0, a missing key, or a measured profile shorter than the run.
    """
    _check_speed(speed)
    check_key(road, key)
    t = jnp.asarray(t)
    t_end = float(np.max(np.asarray(t))) if is_concrete(t) and t.size else 0.0
    check_road_covers(road, vehicle.wheelbase, speed, t_end)
    road = for_vehicle(road, vehicle)
    grid = road_grid(road, vehicle.wheelbase, speed, t_end, 0.0)
    return _wheel_inputs(prepare_road(road, key, grid), vehicle.wheelbase, speed, t)


def _check_speed(speed) -> None:
    if is_concrete(speed):
        arr = np.asarray(speed, dtype=float)
        ok = np.isfinite(arr) & (arr > 0)
        if not np.all(ok):
            raise ValueError(
                f"speed must be > 0 m/s and finite, got {float(arr[~ok].ravel()[0])!r}"
            )


# Public-in-package names for the time-domain simulation (ride_jax._response.simulate), so it
# imports no
# private names of this module.
sample_wheel_inputs = _wheel_inputs
check_speed = _check_speed
