"""Road displacement under the four wheels as functions of time: the time-domain model's input.

Positions along the road: at ``t = 0`` the rear wheels stand at ``x = 0`` and the front wheels at
``x = wheelbase`` for the random and measured roads (so the whole car stands on the profile from
the start), and the event of an :class:`~ride_jax._road.roads.EventRoad` starts ``position`` metres
ahead
of the front wheels. Each wheel travels at ``speed``; the rear wheels see the front wheels' track
``wheelbase / speed`` seconds later. Corner order: 1 front left, 2 front right, 3 rear right,
4 rear left; the left track feeds corners 1 and 4, the right track corners 2 and 3.

A seeded ISO 8608 road is **one profile in space**, fixed by the road and the key alone: a
periodic sum of cosines on the lattice ``n_k = k / P`` (``P = N dx``, ``dx = 1 / (8 n_max)``,
``N = 2^18`` points, so ``P`` = 3277 m for the usual 10 cycles/m; more points when ``n_min``
asks for longer waves), evaluated by one inverse FFT on the fixed grid ``x_j = j dx`` and read
at any position by linear interpolation (periodically, so a run longer than ``P`` repeats
it). Each line's amplitude is exact, not sampled: ``A_k^2 / 2 = int G_d`` over the line's
cell ``[n_k - dn/2, n_k + dn/2]`` clipped to the band, so the variance over a period is exactly the
PSD integral over ``[n_min, n_max]`` and the periodogram over a period equals the cell average of
``G_d`` on every line (no scatter). The phases are uniform random from the key. Duration, time
step, speed and wheelbase only choose where the profile is read: the same key gives the same
heights at the same positions.

The right track has the same line amplitudes (so the same variance, exactly) and the phase of the
left line shifted by ``+-arccos(gamma(n_k))`` with a random sign, so its cross-spectrum with the
left track is ``gamma(n_k) G_d`` on every line (real part; the random-sign imaginary parts average
out, as for a real ensemble cross-spectrum), with ``gamma`` from
:func:`ride_jax._road.roads.track_coherence`. Identical tracks are the same array.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .._vehicle.vehicle import Vehicle
from .crg import CRGRoad, check_crg_covers, crg_wheel_heights
from .roads import (
    N0,
    EventRoad,
    ISO8608Road,
    ProfileRoad,
    Road,
    SineRoad,
    for_vehicle,
    track_coherence,
)

__all__ = ["wheel_inputs", "iso8608_profile", "ProfileGrid", "line_amplitudes"]

_POINTS_PER_SHORTEST_WAVE = 8
_PERIOD_POINTS = 2**18  # 3277 m at dx = 1/80 m: longer than any usual run, 4 MB per road
_LINES_BELOW_N_MIN = 16  # at least this many lattice lines below n_min, so its cell is resolved


class ProfileGrid(NamedTuple):
    """Static size of an ISO 8608 realisation: ``n_points`` samples ``dx`` metres apart (one
    period of the road)."""

    n_points: int
    dx: float


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PeriodicProfile:
    """A realised ISO 8608 road: heights ``z`` (N, 2) (left, right) at ``x = j dx``, period
    ``N dx``; read by periodic linear interpolation."""

    z: jax.Array
    dx: float = dataclasses.field(metadata=dict(static=True))


def profile_grid(road: ISO8608Road, length: float = 0.0) -> ProfileGrid:
    """Grid of an ISO 8608 road (concrete band only; ``length`` is ignored: the grid belongs to
    the road, not to the run)."""
    n_max = float(road.n_max) if is_concrete(road.n_max) and np.ndim(road.n_max) == 0 else 10.0
    n_min = float(road.n_min) if is_concrete(road.n_min) and np.ndim(road.n_min) == 0 else 0.01
    dx = 1.0 / (_POINTS_PER_SHORTEST_WAVE * n_max)
    n = _PERIOD_POINTS
    while n * dx * n_min < _LINES_BELOW_N_MIN:
        n *= 2
    return ProfileGrid(n, dx)


def _psd_antiderivative(road: ISO8608Road, n):
    """``int_0^n G_d`` up to a constant, for the power law (any waviness, also w = 1)."""
    w = jnp.asarray(road.waviness, dtype=float)
    n = jnp.maximum(n, 1e-300)
    near_one = jnp.abs(1.0 - w) < 1e-9
    e = jnp.where(near_one, 0.5, 1.0 - w)  # safe exponent on the branch not taken
    power = ((n / N0) ** e - 1.0) / e  # -> log(n / n0) as w -> 1
    return road.gd_n0 * N0 * jnp.where(near_one, jnp.log(n / N0), power)


def line_amplitudes(road: ISO8608Road, grid: ProfileGrid) -> jax.Array:
    """Amplitudes ``A_k`` (N/2 + 1,), m, of the cosines ``n_k = k / (N dx)`` of a realisation:
    ``A_k^2 / 2`` is the integral of ``G_d`` over the line's cell within the band."""
    n, dx = grid
    dn = 1.0 / (n * dx)
    k = jnp.arange(n // 2 + 1)
    lo = jnp.clip((k - 0.5) * dn, road.n_min, road.n_max)
    hi = jnp.clip((k + 0.5) * dn, road.n_min, road.n_max)
    power = jnp.where(hi > lo, _psd_antiderivative(road, hi) - _psd_antiderivative(road, lo), 0.0)
    amp = jnp.sqrt(2.0 * jnp.maximum(power, 0.0))
    return amp.at[0].set(0.0).at[-1].set(0.0)  # no mean, no Nyquist line (below n_max anyway)


def _iso8608_tracks(road: ISO8608Road, key: jax.Array, grid: ProfileGrid) -> jax.Array:
    """Left and right heights (n_points, 2), m, on the grid ``x = j dx`` (one period)."""
    n, dx = grid
    freq = jnp.arange(n // 2 + 1) / (n * dx)  # cycles/m
    amp = line_amplitudes(road, grid)
    key_left, key_sign = jax.random.split(key)
    phase_left = jax.random.uniform(key_left, freq.shape, maxval=2 * jnp.pi)
    # irfft(X)[j] = sum_k A_k cos(2 pi k j / n + phi_k) when X_k = n A_k e^{i phi_k} / 2.
    to_heights = lambda c: jnp.fft.irfft(c * (n / 2), n=n)  # noqa: E731
    left = to_heights(amp * jnp.exp(1j * phase_left))
    if road.tracks == "identical":
        return jnp.stack([left, left], axis=-1)
    # The coherence only matters inside the band: below n_max, the first quarter of the lines
    # (dx = 1 / (8 n_max)); the lines above carry no amplitude.
    live = min(n // 2 + 1, n // _POINTS_PER_SHORTEST_WAVE + 2)
    gamma = jnp.clip(track_coherence(road, freq[:live]), -1.0, 1.0)
    gamma = jnp.concatenate([gamma, jnp.zeros(n // 2 + 1 - live, dtype=gamma.dtype)])
    sign = jnp.where(jax.random.bernoulli(key_sign, 0.5, freq.shape), 1.0, -1.0)
    right = to_heights(amp * jnp.exp(1j * (phase_left + sign * jnp.arccos(gamma))))
    return jnp.stack([left, right], axis=-1)


def _read_periodic(road: PeriodicProfile, x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Left and right heights at positions ``x`` (m), linear between grid points, periodic."""
    n = road.z.shape[0]
    s = x / road.dx
    i = jnp.floor(s)
    frac = s - i
    i0 = jnp.mod(i.astype(jnp.int64 if s.dtype == jnp.float64 else jnp.int32), n)
    i1 = jnp.mod(i0 + 1, n)
    z0, z1 = road.z[i0], road.z[i1]
    z = z0 + frac[..., None] * (z1 - z0)
    return z[..., 0], z[..., 1]


def iso8608_profile(road: ISO8608Road, *, length: float, key: jax.Array) -> tuple:
    """A random ISO 8608 profile: distances ``x`` (N,) and heights ``z`` (N, 2) (left, right), m.

    Arguments:
        road: the :class:`ISO8608Road` (class, waviness, band, track coherence; an isotropic
            road needs ``track_width``).
        length: metres of road wanted, > 0.
        key: a JAX PRNG key; the same key gives the same road: the first ``length`` metres of
            the one profile every run with this key drives on.

    Returns:
        ``(x, z)`` with ``x = j dx``, ``dx = 1 / (8 n_max)``, ``x[-1] >= length`` (at least one
        period, ``N dx``, of the road).
    """
    if not length > 0:
        raise ValueError(f"length must be > 0 m, got {length!r}")
    _check_key(road, key)
    grid = profile_grid(road)
    period = _iso8608_tracks(road, key, grid)
    count = max(int(math.ceil(float(length) / grid.dx)) + 1, grid.n_points)
    x = jnp.arange(count) * grid.dx
    z = jnp.take(period, jnp.arange(count) % grid.n_points, axis=0)
    return x, z


def _check_key(road: Road, key) -> None:
    if isinstance(road, ISO8608Road) and key is None:
        raise ValueError(
            "key is required for a random ISO 8608 road: pass key=jax.random.key(SEED)"
        )


def _event_height(road: EventRoad, s: jax.Array) -> jax.Array:
    """Event height (m) at distance ``s`` past the start of the event."""
    if road.kind == "step":
        return jnp.where(s >= 0, road.height, 0.0)
    inside = (s >= 0) & (s <= road.length)
    bump = road.height * jnp.sin(jnp.pi * jnp.clip(s, 0.0, road.length) / road.length)
    bump = jnp.where(inside, bump, 0.0)
    return -bump if road.kind == "pothole" else bump


def prepare_road(road: Road, key: jax.Array | None, grid: ProfileGrid | None) -> Road:
    """Realise a random road once: an ISO 8608 road becomes its profile on ``grid``."""
    if isinstance(road, ISO8608Road):
        return PeriodicProfile(z=_iso8608_tracks(road, key, grid), dx=grid.dx)
    return road


def _wheel_inputs(road: Road, wheelbase: jax.Array, speed: jax.Array, t: jax.Array) -> jax.Array:
    """Traceable core of :func:`wheel_inputs` for a prepared road (see :func:`prepare_road`).

    ``wheelbase`` and ``t`` broadcast against each other; the result has their broadcast shape
    plus a trailing axis of 4 wheels. Before ``t = 0`` every wheel's input is held at its
    ``t = 0`` value.
    """
    t = jnp.maximum(jnp.asarray(t), 0.0)
    if isinstance(road, SineRoad):
        delay = wheelbase / speed
        omega = 2 * jnp.pi * road.frequency_hz
        front = road.amplitude * jnp.sin(omega * t)
        # Rear wheels: nothing before the delay, then the same sine, delayed (a real road) or
        # in phase with the front (rear="in_phase", the input the paper's numbers fit).
        lag = delay if road.rear == "delayed" else 0.0
        rear = jnp.where(t >= delay, road.amplitude * jnp.sin(omega * (t - lag)), 0.0)
        wheels = [front, front, rear, rear]
    elif isinstance(road, EventRoad):
        s_front = speed * t - road.position
        front = _event_height(road, s_front)
        rear = _event_height(road, s_front - wheelbase)
        wheels = [front, front, rear, rear]
    elif isinstance(road, PeriodicProfile):
        front_left, front_right = _read_periodic(road, speed * t + wheelbase)
        rear_left, rear_right = _read_periodic(road, speed * t)
        wheels = [front_left, front_right, rear_right, rear_left]
    elif isinstance(road, ProfileRoad):
        x = road.x - road.x[0]
        wheels = _read_tracks(x, road.z, speed * t + wheelbase, speed * t)
    elif isinstance(road, CRGRoad):
        wheels = crg_wheel_heights(road, wheelbase, speed * t)
    else:
        raise ValueError(
            f"road must be a SineRoad, ISO8608Road, EventRoad or ProfileRoad, got {road!r}"
        )
    return jnp.stack(jnp.broadcast_arrays(*wheels), axis=-1)


def _read_tracks(x, z, x_front, x_rear) -> list[jax.Array]:
    left = lambda p: jnp.interp(p, x, z[:, 0])  # noqa: E731
    right = lambda p: jnp.interp(p, x, z[:, 1])  # noqa: E731
    return [left(x_front), right(x_front), right(x_rear), left(x_rear)]


def check_road_covers(road: Road, wheelbase, speed, t_end) -> None:
    """Raise ValueError if a measured profile is shorter than the run (concrete values only)."""
    if isinstance(road, CRGRoad):
        check_crg_covers(road, wheelbase, speed, t_end)
        return
    if not isinstance(road, ProfileRoad) or not (
        is_concrete(road.x) and is_concrete(speed) and is_concrete(wheelbase)
    ):
        return
    x = np.asarray(road.x, dtype=float)
    if x.ndim != 1:
        return
    need = float(np.max(np.asarray(speed))) * float(t_end) + float(np.max(np.asarray(wheelbase)))
    have = float(x[-1] - x[0])
    if have < need * (1 - 1e-12):
        raise ValueError(
            f"profile is {have:.6g} m long but the run needs speed * duration + wheelbase = "
            f"{need:.6g} m; shorten the duration, lower the speed or give a longer profile"
        )


def wheel_inputs(
    road: Road, vehicle: Vehicle, *, speed: float, t: jax.Array, key: jax.Array | None = None
) -> jax.Array:
    """Road displacement under each wheel at times ``t``.

    Arguments:
        road: a :class:`SineRoad`, :class:`ISO8608Road`, :class:`EventRoad` or
            :class:`ProfileRoad`.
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
    _check_key(road, key)
    t = jnp.asarray(t)
    t_end = float(np.max(np.asarray(t))) if is_concrete(t) and t.size else 0.0
    check_road_covers(road, vehicle.wheelbase, speed, t_end)
    road = for_vehicle(road, vehicle)
    grid = road_grid(road, vehicle.wheelbase, speed, t_end, 0.0)
    return _wheel_inputs(prepare_road(road, key, grid), vehicle.wheelbase, speed, t)


def road_grid(road: Road, wheelbase, speed, t_end: float, dt: float) -> ProfileGrid | None:
    """Static grid of an ISO 8608 road for a run to ``t_end`` (None for other roads)."""
    if not isinstance(road, ISO8608Road):
        return None
    if road.tracks == "isotropic" and road.track_width is None:
        raise ValueError(
            "track_width is required for tracks='isotropic' in the time domain: set "
            "ISO8608Road(track_width=M) or use ride_jax.for_vehicle(road, vehicle)"
        )
    return profile_grid(road)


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
check_key = _check_key
check_speed = _check_speed
