"""ISO 8608 random roads: the PSD, the left/right track coherence, and seeded realisations.

ISO 8608 spatial PSD (one-sided, displacement): ``G_d(n) = G_d(n0) (n / n0)^-w`` with
``n0 = 0.1`` cycles/m, zero outside ``[n_min, n_max]``.

Left/right tracks (:func:`track_coherence` returns the *coherency* ``gamma(n)``, the real
cross-spectrum of the two tracks divided by their common PSD, an amplitude ratio in [0, 1]; the
squared coherence of signal processing is ``gamma(n)^2``):

- ``identical``: ``gamma = 1`` (one profile under both tracks; the standard tuning problem).
- ``independent``: ``gamma = 0``.
- ``isotropic``: the isotropic road of Dodds & Robson (1973, "The description of road surface
  roughness", J. Sound Vib. 31(2), 175-183): a surface whose statistics do not depend on the
  direction, seen along two parallel tracks ``B`` (the track width, m) apart. For a profile PSD
  ``G_d ~ n^-w`` the two-dimensional spectrum is ``~ kappa^-(w+1)``, and (Basset's integral)
  ``gamma(n) = 2^(1 - nu) / Gamma(nu) a^nu K_nu(a)``, ``a = 2 pi n B``, ``nu = w / 2``; for
  ``w = 2`` that is ``gamma(n) = 2 pi n B K1(2 pi n B)`` (K1 the modified Bessel function of the
  second kind). The physically realistic choice, and the command line's default.
- ``coherent``: ``gamma(n) = exp(-n / n_coherence)`` (long waves common to both tracks, short ones
  not). An ad hoc model kept for compatibility: no published source was found for it; it ignores
  the track width. Prefer ``isotropic``.

A seeded realisation is **one profile in space**, fixed by the road and the key alone: a
periodic sum of cosines on the lattice ``n_k = k / P`` (``P = N dx``, ``dx = 1 / (8 n_max)``,
``N = 2^18`` points, so ``P`` = 3277 m for the usual 10 cycles/m; more points when ``n_min``
asks for longer waves), evaluated by one inverse FFT on the fixed grid ``x_j = j dx`` and read
at any position by linear interpolation (periodically, so a run longer than ``P`` repeats
it). Each line's amplitude is exact, not sampled: ``A_k^2 / 2 = int G_d`` over the line's
cell ``[n_k - dn/2, n_k + dn/2]`` clipped to the band, so the variance over a period is exactly the
PSD integral over ``[n_min, n_max]`` and the periodogram over a period equals the cell average of
``G_d`` on every line (no scatter). The phases are uniform random from the key. Duration, time
step, speed and wheelbase only choose where the profile is read: the same key gives the same
heights at the same positions. At ``t = 0`` the rear wheels stand at ``x = 0`` and the front
wheels at ``x = wheelbase``.

The right track has the same line amplitudes (so the same variance, exactly) and the phase of the
left line shifted by ``+-arccos(gamma(n_k))`` with a random sign, so its cross-spectrum with the
left track is ``gamma(n_k) G_d`` on every line (real part; the random-sign imaginary parts average
out, as for a real ensemble cross-spectrum). Identical tracks are the same array.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .base import Road, check_value

__all__ = [
    "N0",
    "ISO8608_CLASSES",
    "TRACKS",
    "ISO8608Road",
    "iso8608_road",
    "iso8608_psd",
    "track_coherence",
    "isotropic_coherence",
    "vehicle_track_width",
    "ProfileGrid",
    "PeriodicProfile",
    "profile_grid",
    "line_amplitudes",
    "iso8608_profile",
]

N0 = 0.1  # cycles/m, ISO 8608 reference spatial frequency
# Geometric-mean G_d(n0) of each class, m^3 (ISO 8608; class bounds are half and double).
ISO8608_CLASSES: dict[str, float] = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}
TRACKS = ("identical", "independent", "coherent", "isotropic")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ISO8608Road(Road):
    """A stationary random road with the ISO 8608 displacement PSD.

    Attributes:
        gd_n0: G_d(n0) at n0 = 0.1 cycles/m, m^3 (class C geometric mean: 256e-6).
        waviness: exponent w (ISO 8608: 2).
        n_min, n_max: spatial band, cycles/m (usual: 0.01-10).
        n_coherence: cycles/m, scale of the left/right coherence for ``tracks="coherent"``.
        tracks: static; ``"identical"``, ``"independent"``, ``"coherent"`` or ``"isotropic"``
            (see the module docstring for each model and its source).
        track_width: m, distance between the left and right tracks for ``tracks="isotropic"``;
            None (default) takes the vehicle's (:func:`vehicle_track_width`) wherever a vehicle
            is at hand (frequency response, :func:`ride_jax.wheel_inputs`, the command line,
            :func:`for_vehicle`).

    A seeded realisation is one profile in space (see the module docstring): the same
    key gives the same heights at the same positions whatever the run's duration, step, speed or
    wheelbase.
    """

    gd_n0: jax.Array | float = ISO8608_CLASSES["C"]
    waviness: jax.Array | float = 2.0
    n_min: jax.Array | float = 0.01
    n_max: jax.Array | float = 10.0
    n_coherence: jax.Array | float = 0.2
    tracks: Literal["identical", "independent", "coherent", "isotropic"] = dataclasses.field(
        default="identical", metadata=dict(static=True)
    )
    track_width: jax.Array | float | None = None

    def __post_init__(self):
        if self.track_width is not None:
            check_value("track_width", self.track_width, "pos", "m")
        if self.tracks not in TRACKS:
            raise ValueError(f"tracks must be one of {', '.join(TRACKS)}, got {self.tracks!r}")
        for name, unit in (
            ("gd_n0", "m^3"),
            ("waviness", ""),
            ("n_min", "cycles/m"),
            ("n_max", "cycles/m"),
            ("n_coherence", "cycles/m"),
        ):
            check_value(name, getattr(self, name), "pos", unit)
        if (
            is_concrete(self.n_min)
            and is_concrete(self.n_max)
            and np.ndim(self.n_min) == 0
            and np.ndim(self.n_max) == 0
            and not float(self.n_min) < float(self.n_max)
        ):
            raise ValueError(
                f"n_min must be < n_max, got n_min={float(self.n_min)!r}, "
                f"n_max={float(self.n_max)!r} cycles/m"
            )

    stationary = True
    random = True

    def corner_heights(self, wheelbase, speed, t):
        raise ValueError("an ISO 8608 road is random: realise it first (Road.realise with a key)")

    @property
    def paired(self) -> bool:
        return self.tracks == "identical"

    def _class_name(self) -> str | None:
        """The ISO 8608 class whose geometric mean this road is (default waviness, band and
        coherence scale), or None."""
        default = ISO8608Road()
        same = all(
            float(getattr(self, f)) == float(getattr(default, f))
            for f in ("waviness", "n_min", "n_max", "n_coherence")
        )
        if not same:
            return None
        return next((c for c, g in ISO8608_CLASSES.items() if g == float(self.gd_n0)), None)

    def spec(self) -> str | None:
        cls = self._class_name()
        return None if cls is None else f"iso8608:{cls}"

    def label(self) -> str:
        cls = self._class_name()
        return f"class {cls}" if cls is not None else f"Gd {float(self.gd_n0):.3g}"

    def for_vehicle(self, vehicle) -> ISO8608Road:
        """Isotropic tracks without ``track_width`` get the vehicle's (:func:`vehicle_track_width`,
        of the first design of a batch)."""
        if self.tracks != "isotropic" or self.track_width is not None:
            return self
        return dataclasses.replace(self, track_width=_first_track_width(vehicle.half_track))

    def realisation_grid(self) -> ProfileGrid:
        if self.tracks == "isotropic" and self.track_width is None:
            raise ValueError(
                "track_width is required for tracks='isotropic' in the time domain: set "
                "ISO8608Road(track_width=M) or use ride_jax.for_vehicle(road, vehicle)"
            )
        return profile_grid(self)

    def realise(self, key, grid) -> PeriodicProfile:
        return PeriodicProfile(z=_iso8608_tracks(self, key, grid), dx=grid.dx)

    def psd(self, n) -> jax.Array:
        return iso8608_psd(self, n)

    def coherence(self, n, *, track_width=None) -> jax.Array:
        return track_coherence(self, n, track_width=track_width)


def iso8608_road(road_class: str = "C", **kwargs) -> ISO8608Road:
    """An ISO 8608 road of a class ``"A"`` .. ``"H"`` (geometric-mean G_d(n0)).

    Raises:
        ValueError: for an unknown class.
    """
    cls = str(road_class).upper()
    if cls not in ISO8608_CLASSES:
        raise ValueError(f"unknown ISO 8608 road class {road_class!r}; valid: A-H")
    return ISO8608Road(gd_n0=ISO8608_CLASSES[cls], **kwargs)


def iso8608_psd(road: ISO8608Road, n: jax.Array) -> jax.Array:
    """One-sided spatial displacement PSD G_d(n), m^3, at spatial frequencies ``n`` (cycles/m)."""
    n = jnp.asarray(n)
    inside = (n >= road.n_min) & (n <= road.n_max)
    safe = jnp.where(inside, n, N0)
    return jnp.where(inside, road.gd_n0 * (safe / N0) ** (-road.waviness), 0.0)


def vehicle_track_width(vehicle) -> jax.Array:
    """Track width of a vehicle, m: the mean of its front and rear tracks
    (``sum(half_track) / 2`` over the four corners); leading batch axes are kept."""
    return _track_width(vehicle.half_track)


@jax.jit  # one program for a concrete vehicle, not one per eager operation
def _track_width(half_track) -> jax.Array:
    return jnp.sum(jnp.asarray(half_track), axis=-1) / 2.0


@jax.jit
def _first_track_width(half_track) -> jax.Array:
    """The track width of the first design of a batch (of the one design), m."""
    return jnp.reshape(_track_width(half_track), (-1,))[0]


# Trapezoid panels of _bessel_k_scaled: 48 keep 1e-14 from a = 1e-3 up (its docstring). Its
# 49 nodes t_j = j h are indexed as a 7 x 7 square, j = 7 q + r (_exp_multiples).
_K_SIDE = 7
_K_PANELS = _K_SIDE**2 - 1


def _exp_multiples(x):
    """``exp(j x)`` for ``j = 0 .. _K_PANELS``, as ``(..., 7, 7)`` arrays indexed ``[q, r]``
    with ``j = 7 q + r``: the product ``exp(7 q x) exp(r x)`` costs 14 exponentials a node
    where ``exp(j x)`` costs 49 (2 ulp against 1)."""
    r = np.arange(_K_SIDE)
    x = x[..., None]
    return jnp.exp(x * (_K_SIDE * r))[..., :, None] * jnp.exp(x * r)[..., None, :]


@jax.custom_jvp
def _bessel_k_scaled(nu, a):
    """``g = 2^(1 - nu) / Gamma(nu) a^nu K_nu(a)`` for ``a > 0``, ``nu > 0`` (1 at ``a -> 0``);
    ``nu`` and ``a`` of one shape.

    From ``K_nu(a) = int_0^inf exp(-a cosh t) cosh(nu t) dt``: the integrand is smooth and decays
    double-exponentially, so the trapezoidal rule on ``[0, t_max]`` converges geometrically
    (``t_max`` where ``a cosh t = 60``). 48 panels give 1e-14 absolute for ``a >= 1e-3``,
    ``nu <= 1.5`` (on a 1.5 m track, spatial frequencies from 1e-4 cycles/m, two decades below
    ISO 8608's band), and 3e-9 at ``a = 1e-6`` (tested against scipy's ``kv``). 96 panels
    would keep 1e-14 down to ``a = 1e-6`` at twice the cost; with them this quadrature was
    most of an isotropic road's stationary response (516 against 349 us a design with 48;
    BENCHMARKS.md, 2026-12-17). The nodes are equally spaced, so ``cosh t`` and ``cosh nu t``
    come from :func:`_exp_multiples`, leaving one exponential a node, ``exp(-a (cosh t - 1))``
    (on jaxlib 0.12.1 the coherence of a design's 252 nodes took 78-84 against 135 us).

    The derivative (a custom JVP) is that of ``g`` itself, from the same nodes: by
    ``d/da (a^nu K_nu) = -a^nu K_(nu-1)`` and ``dK_nu/dnu = int exp(-a cosh t) t sinh(nu t) dt``,
    whose integrands are products of the value's. It agrees with mpmath to 1e-14 and its own
    derivative to 1e-12 (tested against closed forms: the waviness derivative at ``nu`` = 1/2
    and 1, the track width's first and second derivatives at ``nu`` = 1), and reverse mode
    keeps three numbers a node, not 49 samples (the isotropic gradient 1.1-1.2x faster on
    jaxlib 0.12.1, 1.7x on 0.9.2). The prefactor is formed in logs (``a^nu`` underflows and
    ``K_nu`` overflows for small ``a``).
    """
    log_pre, h, sums = _k_quadrature(nu, a, with_derivatives=False)
    return jnp.exp(log_pre) * h * sums[0]


def _k_quadrature(nu, a, *, with_derivatives: bool):
    """log of ``2^(1 - nu) / Gamma(nu) a^nu exp(-a)``, the step ``h`` and the trapezoid sums
    ``sum(w e cosh nu t)`` (and ``sum(w e cosh (nu - 1) t)``, ``sum(w e t sinh nu t)``) with
    ``e = exp(-a (cosh t - 1))``, of :func:`_bessel_k_scaled`."""
    t_max = jnp.arccosh(jnp.maximum(60.0 / a, 1.0 + 1e-12)) + 1.0
    h = t_max / _K_PANELS
    up, down = _exp_multiples(h), _exp_multiples(-h)
    nu_up, nu_down = _exp_multiples(nu * h), _exp_multiples(-nu * h)
    e = jnp.exp(-a[..., None, None] * (0.5 * (up + down) - 1.0))
    w = np.ones((_K_SIDE, _K_SIDE))
    w[0, 0] = w[-1, -1] = 0.5  # the trapezoid's end nodes, j = 0 and j = 48
    we = w * e
    sums = [jnp.sum(we * (0.5 * (nu_up + nu_down)), axis=(-2, -1))]
    if with_derivatives:
        j = _K_SIDE * np.arange(_K_SIDE)[:, None] + np.arange(_K_SIDE)[None, :]
        sums.append(jnp.sum(we * (0.5 * (nu_up * down + nu_down * up)), axis=(-2, -1)))
        sums.append(h * jnp.sum(we * (j * (0.5 * (nu_up - nu_down))), axis=(-2, -1)))
    log_pre = (1.0 - nu) * jnp.log(2.0) - jax.scipy.special.gammaln(nu) + nu * jnp.log(a) - a
    return log_pre, h, sums


@_bessel_k_scaled.defjvp
def _bessel_k_scaled_jvp(primals, tangents):
    nu, a = primals
    d_nu, d_a = tangents
    log_pre, h, (k_nu, k_nu_1, dk_dnu) = _k_quadrature(nu, a, with_derivatives=True)
    scale = jnp.exp(log_pre) * h
    g = scale * k_nu
    g_a = -scale * k_nu_1
    g_nu = g * (jnp.log(0.5 * a) - jax.scipy.special.digamma(nu)) + scale * dk_dnu
    return g, g_a * d_a + g_nu * d_nu


def isotropic_coherence(n, track_width, waviness=2.0) -> jax.Array:
    """Coherency of two parallel tracks on an isotropic road (Dodds & Robson 1973).

    Arguments:
        n: spatial frequencies, cycles/m (any shape, >= 0).
        track_width: distance between the tracks ``B``, m (> 0; broadcasts with ``n``).
        waviness: ``w`` of the profile PSD ``G_d ~ n^-w`` (> 0; ISO 8608: 2).

    Returns:
        ``gamma(n) = 2^(1 - nu) / Gamma(nu) a^nu K_nu(a)``, ``a = 2 pi n B``, ``nu = w / 2``:
        the real cross-spectrum / PSD (coherency, not squared), 1 at ``n = 0``, decreasing to 0;
        for ``w = 2``, ``a K1(a)``.
    """
    n, track_width, waviness = jnp.broadcast_arrays(
        jnp.asarray(n, dtype=float),
        jnp.asarray(track_width, dtype=float),
        jnp.asarray(waviness, dtype=float),
    )
    a = 2 * jnp.pi * n * track_width
    positive = a > 1e-9
    g = _bessel_k_scaled(waviness / 2.0, jnp.where(positive, a, 1.0))
    return jnp.where(positive, g, 1.0)


def track_coherence(road: ISO8608Road, n: jax.Array, *, track_width=None) -> jax.Array:
    """Coherency ``gamma(n)`` of the left and right tracks at spatial frequencies ``n``.

    Arguments:
        road: the :class:`ISO8608Road` (its ``tracks`` model, see the module docstring).
        n: spatial frequencies, cycles/m.
        track_width: m, the vehicle's track width, used by ``tracks="isotropic"`` when the road
            does not fix one (``road.track_width`` None).

    Returns:
        the real cross-spectrum of the tracks divided by their PSD (0..1), ``n``'s shape; the
        squared coherence is its square.

    Raises:
        ValueError: for isotropic tracks with no track width from the road or the argument.
    """
    n = jnp.asarray(n)
    if road.tracks == "identical":
        return jnp.ones_like(n)
    if road.tracks == "independent":
        return jnp.zeros_like(n)
    if road.tracks == "isotropic":
        width = road.track_width if road.track_width is not None else track_width
        if width is None:
            raise ValueError(
                "track_width is required for tracks='isotropic': set ISO8608Road(track_width=M) "
                "or pass the vehicle's (ride_jax.for_vehicle(road, vehicle))"
            )
        return isotropic_coherence(n, width, road.waviness)
    return jnp.exp(-n / road.n_coherence)


# -- realisations ----------------------------------------------------------------------------------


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
class PeriodicProfile(Road):
    """A realised ISO 8608 road: heights ``z`` (N, 2) (left, right) at ``x = j dx``, period
    ``N dx``; read by periodic linear interpolation."""

    z: jax.Array
    dx: float = dataclasses.field(metadata=dict(static=True))

    def corner_heights(self, wheelbase, speed, t):
        front_left, front_right = _read_periodic(self, speed * t + wheelbase)
        rear_left, rear_right = _read_periodic(self, speed * t)
        return front_left, front_right, rear_right, rear_left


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
    road.check_key(key)
    grid = profile_grid(road)
    period = _iso8608_tracks(road, key, grid)
    count = max(int(math.ceil(float(length) / grid.dx)) + 1, grid.n_points)
    x = jnp.arange(count) * grid.dx
    z = jnp.take(period, jnp.arange(count) % grid.n_points, axis=0)
    return x, z
