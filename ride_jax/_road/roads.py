"""Roads: the paper's sine, ISO 8608 random profiles, discrete events and measured profiles.

Every road is a PyTree (array fields are leaves, choices are static). Wheel order is the model's
corner order: 1 front left, 2 front right, 3 rear right, 4 rear left; the rear wheels see the
front wheels' track delayed by wheelbase / speed.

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
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .crg import CRGRoad, crg_for_vehicle, crg_road

__all__ = [
    "ISO8608_CLASSES",
    "N0",
    "SineRoad",
    "ISO8608Road",
    "EventRoad",
    "ProfileRoad",
    "Road",
    "iso8608_road",
    "iso8608_psd",
    "track_coherence",
    "isotropic_coherence",
    "TRACKS",
    "parse_road_spec",
    "for_vehicle",
    "vehicle_track_width",
    "load_profile",
    "profile_road",
]

N0 = 0.1  # cycles/m, ISO 8608 reference spatial frequency
# Geometric-mean G_d(n0) of each class, m^3 (ISO 8608; class bounds are half and double).
ISO8608_CLASSES: dict[str, float] = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}
TRACKS = ("identical", "independent", "coherent", "isotropic")
SINE_REAR = ("delayed", "in_phase")  # SineRoad.rear


def _check(name: str, value, rule: str, unit: str) -> None:
    """Raise ValueError if a concrete value (scalar or batch) breaks ``rule`` ("pos"/"nonneg")."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=float)
    ok = np.isfinite(arr) & ((arr > 0) if rule == "pos" else (arr >= 0))
    if not np.all(ok):
        bad = float(arr[~ok].ravel()[0])
        op = ">" if rule == "pos" else ">="
        raise ValueError(f"{name} must be {op} 0 {unit} and finite, got {bad!r}".replace("  ", " "))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SineRoad:
    """The paper's road: ``u(t) = amplitude sin(2 pi frequency_hz t)`` under the front wheels from
    ``t = 0`` (flat before), the same sine delayed by wheelbase / speed under the rear wheels, left
    and right identical. Defined in time, so speed only sets the rear delay.

    Attributes:
        amplitude: m (the paper: 0.001).
        frequency_hz: Hz (the paper: 0.8; its "5.0265 Hz" is rad/s).
        rear: static; ``"delayed"`` (default, the physical road: the rear wheels meet the front
            wheels' sine ``wheelbase / speed`` later, ``u_rear(t) = u_front(t - L / v)``) or
            ``"in_phase"`` (the rear sine in phase with the front, ``amplitude sin(2 pi f t)``,
            merely switched on at ``t = L / v``: the input that reproduces the paper's printed
            steady-state numbers, see docs/guides/comfort.md; not a road a car can drive on).
    """

    amplitude: jax.Array | float = 0.001
    frequency_hz: jax.Array | float = 0.8
    rear: Literal["delayed", "in_phase"] = dataclasses.field(
        default="delayed", metadata=dict(static=True)
    )

    def __post_init__(self):
        _check("amplitude", self.amplitude, "nonneg", "m")
        _check("frequency_hz", self.frequency_hz, "pos", "Hz")
        if self.rear not in SINE_REAR:
            raise ValueError(f"rear must be one of {', '.join(SINE_REAR)}, got {self.rear!r}")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ISO8608Road:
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

    A seeded realisation is one profile in space (see :mod:`ride_jax._road.wheel_inputs`): the same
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
            _check("track_width", self.track_width, "pos", "m")
        if self.tracks not in TRACKS:
            raise ValueError(f"tracks must be one of {', '.join(TRACKS)}, got {self.tracks!r}")
        for name, unit in (
            ("gd_n0", "m^3"),
            ("waviness", ""),
            ("n_min", "cycles/m"),
            ("n_max", "cycles/m"),
            ("n_coherence", "cycles/m"),
        ):
            _check(name, getattr(self, name), "pos", unit)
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


EVENT_KINDS = ("bump", "pothole", "step")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EventRoad:
    """A single discrete event on an otherwise flat road, the same on both tracks.

    ``bump``: half-sine of ``height`` over ``length``; ``pothole``: the same downwards;
    ``step``: a rise of ``height`` (``length`` unused, a ramp of zero length). The event starts
    ``position`` metres ahead of the front wheels at t = 0.

    Attributes:
        height: m (> 0).
        length: m (> 0 for bump and pothole).
        position: m (>= 0).
        kind: static; one of ``"bump"``, ``"pothole"``, ``"step"``.
    """

    height: jax.Array | float = 0.05
    length: jax.Array | float = 0.5
    position: jax.Array | float = 1.0
    kind: Literal["bump", "pothole", "step"] = dataclasses.field(
        default="bump", metadata=dict(static=True)
    )

    def __post_init__(self):
        if self.kind not in EVENT_KINDS:
            raise ValueError(f"kind must be one of {', '.join(EVENT_KINDS)}, got {self.kind!r}")
        _check("height", self.height, "pos", "m")
        if self.kind != "step":
            _check("length", self.length, "pos", "m")
        _check("position", self.position, "nonneg", "m")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ProfileRoad:
    """A measured profile: heights ``z`` (m) of the left and right tracks at distances ``x`` (m).

    Attributes:
        x: (N,) strictly increasing distances, m; the rear wheels stand at ``x[0]`` at t = 0
            (the front wheels one wheelbase ahead), so a run needs ``speed * duration +
            wheelbase`` metres.
        z: (N, 2) heights of the left and right tracks, m.
        source: static; the file it was read from (:func:`load_profile`), or None for arrays
            (:func:`profile_road`); a design problem file holds it as ``profile:FILE``.
    """

    x: jax.Array
    z: jax.Array
    source: str | None = dataclasses.field(default=None, metadata=dict(static=True))


Road = SineRoad | ISO8608Road | EventRoad | ProfileRoad | CRGRoad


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


def for_vehicle(road, vehicle):
    """The road as ``vehicle`` drives it: fills what the road leaves to the vehicle.

    An isotropic :class:`ISO8608Road` without ``track_width`` gets the vehicle's
    (:func:`vehicle_track_width`, of the first design of a batch); a CRG road without lateral
    wheel positions gets the vehicle's ``half_track`` (one for the whole batch: see
    :func:`ride_jax._road.crg.crg_for_vehicle`). Other roads are returned unchanged.
    """
    if isinstance(road, ISO8608Road) and road.tracks == "isotropic" and road.track_width is None:
        return dataclasses.replace(road, track_width=_first_track_width(vehicle.half_track))
    return crg_for_vehicle(road, vehicle)


def parse_road_spec(
    spec: str, *, tracks: str = "identical", track_width: float | None = None
) -> tuple[Road, int]:
    """Parse a command-line road SPEC into ``(road, seed)``.

    SPEC is one of ``sine[:AMPLITUDE_M:FREQ_HZ[:REAR]]`` (REAR ``delayed`` or ``in_phase``),
    ``iso8608:CLASS[:SEED]``, ``bump:HEIGHT_M:LENGTH_M``, ``pothole:DEPTH_M:LENGTH_M``,
    ``step:HEIGHT_M``, ``profile:FILE``, ``crg:FILE`` (OpenCRG, needs the ``crg`` extra).
    ``tracks`` and ``track_width`` (m) apply to
    ISO 8608 roads.

    Raises:
        ValueError: naming the part of the SPEC that is wrong and what is allowed.
    """
    kind, _, rest = spec.partition(":")
    parts = rest.split(":") if rest else []

    def numbers(names: list[str]) -> list[float]:
        if len(parts) != len(names):
            raise ValueError(
                f"--road {spec!r}: {kind} takes {':'.join(n.upper() for n in names) or 'nothing'}"
            )
        out = []
        for name, p in zip(names, parts, strict=True):
            try:
                out.append(float(p))
            except ValueError:
                raise ValueError(f"--road {spec!r}: {name} must be a number, got {p!r}") from None
        return out

    if kind == "sine":
        if not parts:
            return SineRoad(), 0
        rear = "delayed"
        if len(parts) == 3:  # sine:A:F:REAR, REAR delayed (default) or in_phase
            rear = parts.pop()
            if rear not in SINE_REAR:
                raise ValueError(
                    f"--road {spec!r}: REAR must be one of {', '.join(SINE_REAR)}, got {rear!r}"
                )
        amplitude, freq = numbers(["amplitude_m", "freq_hz"])
        return SineRoad(amplitude=amplitude, frequency_hz=freq, rear=rear), 0
    if kind == "iso8608":
        if len(parts) not in (1, 2):
            raise ValueError(f"--road {spec!r}: iso8608 takes CLASS[:SEED], CLASS one of A-H")
        seed = 0
        if len(parts) == 2:
            try:
                seed = int(parts[1])
            except ValueError:
                raise ValueError(
                    f"--road {spec!r}: SEED must be an integer, got {parts[1]!r}"
                ) from None
        return iso8608_road(parts[0], tracks=tracks, track_width=track_width), seed
    if kind in ("bump", "pothole"):
        height, length = numbers(["height_m", "length_m"])
        return EventRoad(height=height, length=length, kind=kind), 0
    if kind == "step":
        (height,) = numbers(["height_m"])
        return EventRoad(height=height, length=0.0, kind="step"), 0
    if kind == "profile":
        if not rest:
            raise ValueError(f"--road {spec!r}: profile takes FILE")
        return load_profile(rest), 0
    if kind == "crg":
        if not rest:
            raise ValueError(f"--road {spec!r}: crg takes FILE")
        return crg_road(rest), 0
    raise ValueError(
        f"--road {spec!r}: unknown road kind {kind!r}; valid: sine, iso8608, bump, pothole, "
        "step, profile, crg"
    )


def load_profile(path: str) -> ProfileRoad:
    """Load a measured profile from ``.csv`` (columns ``x,z`` or ``x,z_left,z_right``, a header
    line allowed) or ``.npz`` (arrays ``x`` (N,) and ``z`` (N,) or (N, 2)), SI units.

    Raises:
        ValueError: if the file cannot be read, has NaN, fewer than 2 points, or x not increasing.
    """
    from pathlib import Path

    p = Path(path)
    try:
        if p.suffix.lower() == ".npz":
            with np.load(p) as data:
                x, z = np.asarray(data["x"], float), np.asarray(data["z"], float)
        elif p.suffix.lower() == ".csv":
            try:
                table = np.genfromtxt(p, delimiter=",", skip_header=_header_lines(p))
            except ValueError as err:  # ragged rows: numpy's multi-line report, without the path
                detail = " ".join(str(err).split()).replace("Some errors were detected ! ", "")
                raise ValueError(
                    f"profile {path!r}: every row must have the same 2 or 3 columns (x, z[, "
                    f"z_right]); {detail}"
                ) from None
            table = np.atleast_2d(table)
            if table.shape[1] not in (2, 3):
                raise ValueError(
                    f"profile {path!r} must have 2 or 3 columns (x, z[, z_right]), "
                    f"got {table.shape[1]}"
                )
            x, z = table[:, 0], table[:, 1:]
        else:
            raise ValueError(f"profile {path!r} must end in .csv or .npz")
    except OSError as err:
        raise ValueError(f"profile {path!r} cannot be read: {err}") from None
    except KeyError as err:
        raise ValueError(f"profile {path!r} lacks array {err}; needs x and z") from None
    return dataclasses.replace(profile_road(x, z, source=str(path)), source=str(path))


def _header_lines(p) -> int:
    with open(p) as fh:
        first = fh.readline()
    try:
        [float(v) for v in first.split(",")]
        return 0
    except ValueError:
        return 1


def profile_road(x, z, *, source: str = "profile") -> ProfileRoad:
    """Validated :class:`ProfileRoad` from distances ``x`` (N,) and heights ``z`` (N,) or (N, 2).

    Raises:
        ValueError: for NaN or infinite values, fewer than 2 points, or x not strictly increasing.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    if z.ndim == 1 or (z.ndim == 2 and z.shape[1] == 1):
        z = np.repeat(z.reshape(-1, 1), 2, axis=1)
    if x.ndim != 1 or z.shape != (x.shape[0], 2):
        raise ValueError(f"{source}: x must be (N,) and z (N,) or (N, 2), got {x.shape}, {z.shape}")
    if x.shape[0] < 2:
        raise ValueError(f"{source}: needs at least 2 points, got {x.shape[0]}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise ValueError(f"{source}: profile contains NaN or infinite values")
    if not np.all(np.diff(x) > 0):
        i = int(np.argmin(np.diff(x) > 0))
        raise ValueError(
            f"{source}: x must be strictly increasing, but x[{i + 1}] = {x[i + 1]!r} "
            f"<= x[{i}] = {x[i]!r}"
        )
    return ProfileRoad(x=jnp.asarray(x), z=jnp.asarray(z))
