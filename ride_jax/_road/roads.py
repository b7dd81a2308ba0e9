"""Roads: the paper's sine, discrete events and measured profiles; the road SPEC parser.

Every road is a PyTree (array fields are leaves, choices are static) and a
:class:`~ride_jax._road.base.Road`, whose methods are all its consumers ask of it. Wheel order is
the model's corner order: 1 front left, 2 front right, 3 rear right, 4 rear left; the rear wheels
see the front wheels' track delayed by wheelbase / speed. ISO 8608 random roads live in
:mod:`ride_jax._road.iso8608` (re-exported here), OpenCRG surfaces in :mod:`ride_jax._road.crg`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .base import Road, check_value, file_label, is_random, is_road, is_stationary, road_label
from .crg import CRGRoad, crg_road
from .iso8608 import (
    ISO8608_CLASSES,
    N0,
    TRACKS,
    ISO8608Road,
    iso8608_psd,
    iso8608_road,
    isotropic_coherence,
    track_coherence,
    vehicle_track_width,
)

__all__ = [
    "ISO8608_CLASSES",
    "N0",
    "SineRoad",
    "ISO8608Road",
    "EventRoad",
    "ProfileRoad",
    "Road",
    "is_road",
    "is_stationary",
    "is_random",
    "road_label",
    "iso8608_road",
    "iso8608_psd",
    "track_coherence",
    "isotropic_coherence",
    "TRACKS",
    "parse_road_spec",
    "for_vehicle",
    "CRGRoad",
    "vehicle_track_width",
    "load_profile",
    "profile_road",
]

SINE_REAR = ("delayed", "in_phase")  # SineRoad.rear


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SineRoad(Road):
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
        check_value("amplitude", self.amplitude, "nonneg", "m")
        check_value("frequency_hz", self.frequency_hz, "pos", "Hz")
        if self.rear not in SINE_REAR:
            raise ValueError(f"rear must be one of {', '.join(SINE_REAR)}, got {self.rear!r}")

    def corner_heights(self, wheelbase, speed, t):
        delay = wheelbase / speed
        omega = 2 * jnp.pi * self.frequency_hz
        front = self.amplitude * jnp.sin(omega * t)
        # Rear wheels: nothing before the delay, then the same sine, delayed (a real road) or
        # in phase with the front (rear="in_phase", the input the paper's numbers fit).
        lag = delay if self.rear == "delayed" else 0.0
        rear = jnp.where(t >= delay, self.amplitude * jnp.sin(omega * (t - lag)), 0.0)
        return front, front, rear, rear

    def wheel_motion(self, wheelbase: float, speed: float):
        """``t -> (u, u_dot)`` in closed form (NumPy), each wheel flat until the sine reaches
        it."""
        amplitude = float(self.amplitude)
        w = 2 * np.pi * float(self.frequency_hz)
        delay = wheelbase / speed
        start = np.array([0.0, 0.0, delay, delay])  # front, front, rear, rear
        lag = start if self.rear == "delayed" else np.zeros(4)

        def motion(t: float) -> tuple[np.ndarray, np.ndarray]:
            tau = t - lag
            on = t - start >= 0.0
            return (
                np.where(on, amplitude * np.sin(w * tau), 0.0),
                np.where(on, amplitude * w * np.cos(w * tau), 0.0),
            )

        return motion

    @property
    def paired(self) -> bool:
        return True

    def spec(self) -> str:
        rear = ":in_phase" if self.rear == "in_phase" else ""
        return f"sine:{float(self.amplitude)!r}:{float(self.frequency_hz)!r}{rear}"


EVENT_KINDS = ("bump", "pothole", "step")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EventRoad(Road):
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
        check_value("height", self.height, "pos", "m")
        if self.kind != "step":
            check_value("length", self.length, "pos", "m")
        check_value("position", self.position, "nonneg", "m")

    def _height(self, s: jax.Array) -> jax.Array:
        """Event height (m) at distance ``s`` past the start of the event."""
        if self.kind == "step":
            return jnp.where(s >= 0, self.height, 0.0)
        inside = (s >= 0) & (s <= self.length)
        bump = self.height * jnp.sin(jnp.pi * jnp.clip(s, 0.0, self.length) / self.length)
        bump = jnp.where(inside, bump, 0.0)
        return -bump if self.kind == "pothole" else bump

    def corner_heights(self, wheelbase, speed, t):
        s_front = speed * t - self.position
        front = self._height(s_front)
        rear = self._height(s_front - wheelbase)
        return front, front, rear, rear

    @property
    def paired(self) -> bool:
        return True

    def spec(self) -> str | None:
        if float(self.position) != 1.0:  # a SPEC puts the event 1 m ahead
            return None
        if self.kind == "step":
            return f"step:{float(self.height)!r}"
        return f"{self.kind}:{float(self.height)!r}:{float(self.length)!r}"

    def label(self) -> str:
        return self.kind


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ProfileRoad(Road):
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

    def corner_heights(self, wheelbase, speed, t):
        x = self.x - self.x[0]
        left = lambda p: jnp.interp(p, x, self.z[:, 0])  # noqa: E731
        right = lambda p: jnp.interp(p, x, self.z[:, 1])  # noqa: E731
        front, rear = speed * t + wheelbase, speed * t
        return left(front), right(front), right(rear), left(rear)

    def spec(self) -> str | None:
        return None if self.source is None else f"profile:{self.source}"

    def label(self) -> str:
        return type(self).__name__ if self.source is None else file_label(self.source)

    def check_covers(self, wheelbase, speed, t_end: float) -> None:
        """Raise ValueError if the profile is shorter than the run (concrete values only)."""
        if not (is_concrete(self.x) and is_concrete(speed) and is_concrete(wheelbase)):
            return
        x = np.asarray(self.x, dtype=float)
        if x.ndim != 1:
            return
        need = float(np.max(np.asarray(speed))) * float(t_end)
        need += float(np.max(np.asarray(wheelbase)))
        have = float(x[-1] - x[0])
        if have < need * (1 - 1e-12):
            raise ValueError(
                f"profile is {have:.6g} m long but the run needs speed * duration + wheelbase = "
                f"{need:.6g} m; shorten the duration, lower the speed or give a longer profile"
            )


def for_vehicle(road, vehicle):
    """The road as ``vehicle`` drives it: fills what the road leaves to the vehicle
    (:meth:`Road.for_vehicle`).

    An isotropic :class:`ISO8608Road` without ``track_width`` gets the vehicle's
    (:func:`vehicle_track_width`, of the first design of a batch); a CRG road without lateral
    wheel positions gets the vehicle's ``half_track`` (one for the whole batch: see
    :func:`ride_jax._road.crg.crg_for_vehicle`). Other roads are returned unchanged.
    """
    return road.for_vehicle(vehicle) if is_road(road) else road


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
        ValueError: if the file cannot be read, is not a regular file or is over 256 MiB
            (``ride_jax._io.MAX_DATA_BYTES``), has NaN, fewer than 2 points, or x not increasing.
    """
    from pathlib import Path

    from .._io import MAX_DATA_BYTES, check_input_file

    p = Path(path)
    if p.suffix.lower() in (".npz", ".csv"):  # before reading: a FIFO blocks, a huge file fills
        check_input_file(p, what="profile", max_bytes=MAX_DATA_BYTES)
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
