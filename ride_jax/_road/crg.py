"""ASAM OpenCRG road surfaces: the height under each tyre as the car drives the reference line.

Files are read with ``pycrg`` (the ASAM OpenCRG C library's Python bindings; the optional ``crg``
extra, ``pip install 'ride-jax[crg]'``), binary (``KRBI``, ``KDBI``) and ASCII (``LRFI``, ``LDFI``)
payloads alike. The library evaluates the surface (grid, reference-line slope and elevation,
banking, modifiers) at every node ``(u_i, v_j)`` of the file's grid; between nodes OpenCRG
interpolates bilinearly, so ride_jax interpolates those node heights bilinearly too and reproduces
the library's ``uv_to_z`` to round-off at any tyre position, inside jit and under grad.

The car drives along the reference line, centred on it: the left wheels (corners 1 and 4) run at
``v = +half_track``, the right wheels (corners 2 and 3) at ``v = -half_track`` (each corner's own
half track), the rear axle starts at the file's first ``u`` and the front axle one wheelbase ahead.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .base import Road, file_label

__all__ = ["CRGRoad", "crg_road", "crg_for_vehicle"]

_EXTRA = "reading OpenCRG files needs the optional 'crg' extra: pip install 'ride-jax[crg]' (pycrg)"


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CRGRoad(Road):
    """An OpenCRG surface as node heights on its grid (see :func:`crg_road`).

    Attributes:
        z: (N_u, N_v) surface heights at the nodes, m (NaN where the file has no data).
        u0: first ``u`` of the grid, m; the rear axle starts here.
        du: spacing of the cross sections, m.
        v: (N_v,) lateral positions of the long sections, m, increasing (positive to the left).
        half_track: (4,) lateral distance of each corner from the reference line, m, or None to
            take the vehicle's (:func:`ride_jax.for_vehicle`, :func:`ride_jax.wheel_inputs`).
        source: static; the file name (for messages).
    """

    z: jax.Array
    u0: jax.Array | float
    du: jax.Array | float
    v: jax.Array
    half_track: jax.Array | None = None
    source: str = dataclasses.field(default="crg", metadata=dict(static=True))

    def corner_heights(self, wheelbase, speed, t):
        return tuple(crg_wheel_heights(self, wheelbase, speed * t))

    def spec(self) -> str | None:
        # The spec drives the file at the vehicle's track: a road with its own has none.
        return f"crg:{self.source}" if self.half_track is None else None

    def spec_error(self) -> str:
        if self.half_track is None:
            return super().spec_error()
        return (
            f"a design problem file holds crg:FILE driven at the vehicle's half_track; this CRG "
            f"road ({self.source}) sets its own: build it with crg_road(path) and set the "
            "vehicle's half_track instead"
        )

    def label(self) -> str:
        return file_label(self.source) if self.half_track is None else type(self).__name__

    def for_vehicle(self, vehicle) -> CRGRoad:
        return crg_for_vehicle(self, vehicle)

    def check_covers(self, wheelbase, speed, t_end: float) -> None:
        check_crg_covers(self, wheelbase, speed, t_end)


def crg_road(path, half_track=None) -> CRGRoad:
    """Read an OpenCRG file as a road.

    Arguments:
        path: the ``.crg`` file (binary or ASCII payload).
        half_track: m, a number or (4,) per corner (1 front left, 2 front right, 3 rear right,
            4 rear left); None (default) takes the vehicle's when the road is driven.

    Returns:
        :class:`CRGRoad`.

    Raises:
        ValueError: if pycrg is missing, the file cannot be read, or its grid is not uniform in u.
    """
    from .._io import MAX_DATA_BYTES, check_input_file

    try:
        import pycrg
    except ImportError:
        raise ValueError(_EXTRA) from None
    # Before pycrg reads it: a FIFO would block, a huge file fill the memory.
    check_input_file(path, what="crg file", max_bytes=MAX_DATA_BYTES)
    try:
        with pycrg.RoadSurface.open(str(path)) as surface:
            grid = surface.grid()
            u = np.asarray(grid.u, dtype=float)
            v = np.asarray(grid.v, dtype=float)
            uu, vv = np.meshgrid(u, v, indexing="ij")
            z = np.asarray(surface.uv_to_z_many(uu.ravel(), vv.ravel()), dtype=float)
    except (OSError, RuntimeError) as err:
        raise ValueError(f"crg file {str(path)!r} cannot be read: {err}") from None
    z = z.reshape(uu.shape)
    if u.size < 2 or v.size < 2:
        raise ValueError(f"crg file {str(path)!r} needs at least 2 cross and 2 long sections")
    du = float(u[1] - u[0])
    if not np.allclose(np.diff(u), du, rtol=1e-9, atol=1e-12):
        raise ValueError(f"crg file {str(path)!r}: cross sections are not equally spaced in u")
    if half_track is not None:
        half_track = jnp.broadcast_to(jnp.asarray(half_track, dtype=float), (4,))
    return CRGRoad(
        z=jnp.asarray(z),
        u0=float(u[0]),
        du=du,
        v=jnp.asarray(v),
        half_track=half_track,
        source=str(path),
    )


def crg_for_vehicle(road, vehicle):
    """``road`` with the vehicle's tyre positions where a CRG road leaves them open.

    A :class:`CRGRoad` built without ``half_track`` takes the vehicle's (4,) ``half_track``; any
    other road, or a CRG road with its own, is returned unchanged. A batch of designs must share
    one ``half_track`` (one road for the batch): a concrete batch with different tracks raises,
    a traced one gets NaN tyre positions (so its results are NaN, never another design's).

    Raises:
        ValueError: for a concrete batch whose designs have different ``half_track``.
    """
    if not isinstance(road, CRGRoad) or road.half_track is not None:
        return road
    if getattr(vehicle, "half_track", None) is None:  # not a vehicle: the caller's check says so
        return road
    if is_concrete(vehicle.half_track):  # numpy: jnp would stage it out inside a trace
        table = np.reshape(np.asarray(vehicle.half_track, dtype=float), (-1, 4))
        if not np.all(table == table[0]):
            raise ValueError(
                f"{road.source}: the designs have different half_track, but a CRG road without "
                "half_track is driven at one: pass half_track= to crg_road, or run each track "
                "width separately"
            )
        return dataclasses.replace(road, half_track=jnp.asarray(table[0]))
    rows = jnp.reshape(jnp.asarray(vehicle.half_track, dtype=float), (-1, 4))
    same = jnp.all(rows == rows[0])
    return dataclasses.replace(road, half_track=jnp.where(same, rows[0], jnp.nan))


def _corner_lateral(road: CRGRoad) -> jax.Array:
    if road.half_track is None:
        raise ValueError(
            f"{road.source}: the CRG road needs the tyres' lateral positions: pass half_track= "
            "to crg_road or use ride_jax.for_vehicle(road, vehicle)"
        )
    ht = jnp.asarray(road.half_track)
    return jnp.stack([ht[..., 0], -ht[..., 1], -ht[..., 2], ht[..., 3]], axis=-1)


def _column_at(road: CRGRoad, v) -> jax.Array:
    """Heights (N_u,) along the line at lateral position ``v``: linear between long sections."""
    j = jnp.clip(jnp.searchsorted(road.v, v, side="right") - 1, 0, road.v.shape[0] - 2)
    frac = (v - road.v[j]) / (road.v[j + 1] - road.v[j])
    return road.z[:, j] * (1 - frac) + road.z[:, j + 1] * frac


def _along(column: jax.Array, road: CRGRoad, s) -> jax.Array:
    """Linear interpolation of a column at distance ``s`` (m) past ``u0``."""
    q = s / road.du
    i = jnp.clip(jnp.floor(q), 0, column.shape[0] - 2)
    frac = q - i
    i = i.astype(int)
    return column[i] * (1 - frac) + column[i + 1] * frac


def crg_wheel_heights(road: CRGRoad, wheelbase, x_rear) -> list[jax.Array]:
    """Heights under corners 1-4 with the rear axle ``x_rear`` m past the first cross section."""
    lateral = _corner_lateral(road)
    front = x_rear + wheelbase
    out = []
    for corner in range(4):
        column = _column_at(road, lateral[corner])
        out.append(_along(column, road, front if corner < 2 else x_rear))
    return out


def check_crg_covers(road: CRGRoad, wheelbase, speed, t_end) -> None:
    """Raise ValueError if the file is too short or narrow for the run, or has NaN under a tyre
    (concrete values only)."""
    if not all(is_concrete(a) for a in (road.z, road.half_track, wheelbase, speed)):
        return
    if road.half_track is None:
        _corner_lateral(road)
    z = np.asarray(road.z)
    v = np.asarray(road.v)
    length = (z.shape[0] - 1) * float(road.du)
    need = float(np.max(np.asarray(speed))) * float(t_end) + float(np.max(np.asarray(wheelbase)))
    if length < need * (1 - 1e-12):
        raise ValueError(
            f"{road.source}: the CRG road is {length:.6g} m long but the run needs speed * "
            f"duration + wheelbase = {need:.6g} m; shorten the duration or lower the speed"
        )
    lateral = np.asarray(_corner_lateral(road), dtype=float).ravel()
    if lateral.min() < v[0] - 1e-12 or lateral.max() > v[-1] + 1e-12:
        raise ValueError(
            f"{road.source}: tyres at v = {lateral.min():.4g}..{lateral.max():.4g} m but the "
            f"CRG road spans v = {v[0]:.4g}..{v[-1]:.4g} m"
        )
    rows = slice(0, min(z.shape[0], int(np.ceil(need / float(road.du))) + 2))
    lo = np.clip(np.searchsorted(v, lateral, side="right") - 1, 0, v.size - 2)
    cols = np.unique(np.concatenate([lo, lo + 1]))
    bad = ~np.isfinite(z[rows][:, cols])
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(
            f"{road.source}: the CRG road has NaN cells under the tyres (first at u = "
            f"{float(road.u0) + i * float(road.du):.6g} m, v = {v[cols[j]]:.4g} m)"
        )
