"""The road type every road kind derives from: what the models ask of a road.

A road kind is a frozen dataclass registered as a PyTree (array fields are leaves, choices are
static) that subclasses :class:`Road` and implements :meth:`Road.corner_heights`; everything
else has a default that fits a deterministic road. Consumers ask the road, never its class:
the time domain calls :meth:`Road.wheel_heights` (after :meth:`Road.realise` for a random
road), the frequency domain takes a road whose ``stationary`` is true and calls
:meth:`Road.psd` and :meth:`Road.coherence`, a design problem file stores :meth:`Road.spec`.
Corner order: 1 front left, 2 front right, 3 rear right, 4 rear left.
"""

from __future__ import annotations

import abc
import os
from collections.abc import Callable, Hashable
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete

__all__ = ["Road", "is_road", "is_stationary", "is_random", "road_label", "check_value"]


class Road(abc.ABC):
    """A road: heights under the four wheels as a car drives it, and what else consumers ask.

    Subclasses implement :meth:`corner_heights`; the other methods have defaults for a
    deterministic road whose left and right tracks may differ. A stationary random road (one
    with a cross-spectral density: the frequency domain's input) sets ``stationary`` and
    ``random``, implements :meth:`psd`, :meth:`coherence`, :meth:`realisation_grid` and
    :meth:`realise`, and has ``n_min`` and ``n_max`` (cycles/m), the band the frequency
    domain integrates over.
    """

    #: the road has a cross-spectral density (:meth:`psd`, :meth:`coherence`): the frequency
    #: domain's stationary response takes it.
    stationary: ClassVar[bool] = False
    #: a realisation needs a PRNG key (:meth:`realise`).
    random: ClassVar[bool] = False

    @abc.abstractmethod
    def corner_heights(self, wheelbase, speed, t) -> tuple[jax.Array, ...]:
        """Heights under corners 1-4 at times ``t`` (s, >= 0), m: four arrays that broadcast
        with ``wheelbase`` (m) and ``t``; traceable (jit, vmap, grad).

        Arguments:
            wheelbase: m; the rear wheels follow the front ones ``wheelbase / speed`` later.
            speed: forward speed, m/s (> 0).
            t: times, s (already held at 0 before ``t = 0``).
        """

    def wheel_heights(self, wheelbase, speed, t) -> jax.Array:
        """Heights under the four wheels, m: ``t``'s broadcast shape with ``wheelbase`` plus a
        trailing axis of 4 corners; held at the ``t = 0`` value before ``t = 0``."""
        t = jnp.maximum(jnp.asarray(t), 0.0)
        corners = self.corner_heights(wheelbase, speed, t)
        return jnp.stack(jnp.broadcast_arrays(*corners), axis=-1)

    def wheel_motion(self, wheelbase: float, speed: float) -> Callable:
        """``t -> (u, u_dot)``: NumPy (4,) heights (m) and their rates (m/s) at one time ``t``
        (s), for simulators that step in Python (MuJoCo). Default: :meth:`wheel_heights` and its
        derivative in ``t`` (forward mode), compiled once.

        Raises:
            ValueError: for a random road (realise it first: :meth:`realise`).
        """
        if self.random:
            raise ValueError(f"{type(self).__name__} is random: realise it first (a key)")
        heights = jax.jit(
            lambda t: jax.jvp(lambda s: self.wheel_heights(wheelbase, speed, s), (t,), (1.0,))
        )

        def motion(t: float) -> tuple[np.ndarray, np.ndarray]:
            u, u_dot = heights(jnp.asarray(t, dtype=float))
            return np.asarray(u), np.asarray(u_dot)

        return motion

    @property
    def paired(self) -> bool:
        """True when the left and right tracks are identical by construction (static), so a
        model may drive one input per axle."""
        return False

    def spec(self) -> str | None:
        """The road SPEC (:func:`ride_jax.parse_road_spec`) that builds this road, or None."""
        return None

    def spec_error(self) -> str:
        """Why no SPEC builds this road (for a design problem file's message)."""
        return (
            f"a design problem file cannot hold this {type(self).__name__} (no road spec builds "
            "it); use an iso8608, sine, bump, pothole, step, crg:FILE or profile:FILE spec"
        )

    def label(self) -> str:
        """A short name for tables and constraint names."""
        return type(self).__name__

    def for_vehicle(self, vehicle) -> Road:
        """The road as ``vehicle`` drives it (what the road leaves to the vehicle filled in)."""
        return self

    def check_key(self, key) -> None:
        """Raise ValueError if a random road is given no key."""
        if self.random and key is None:
            raise ValueError(
                f"key is required for a random road ({type(self).__name__}): pass "
                "key=jax.random.key(SEED)"
            )

    def check_covers(self, wheelbase, speed, t_end: float) -> None:
        """Raise ValueError if the road is too short (or narrow) for a run to ``t_end`` s
        (concrete values only). Default: an endless road."""
        return None

    def realisation_grid(self) -> Hashable | None:
        """Static size of a random road's realisation (a jit's static argument), or None."""
        return None

    def realise(self, key, grid) -> Road:
        """The road a run drives: a random road's realisation from ``key`` on ``grid``
        (:meth:`realisation_grid`); a deterministic road itself."""
        return self

    def psd(self, n) -> jax.Array:
        """One-sided spatial displacement PSD ``G_d(n)`` of each track, m^3, at spatial
        frequencies ``n`` (cycles/m): stationary roads only."""
        raise ValueError(f"{type(self).__name__} is not a stationary random road (no PSD)")

    def coherence(self, n, *, track_width=None) -> jax.Array:
        """Coherency of the left and right tracks at ``n`` (cycles/m), 0..1, given the
        vehicle's ``track_width`` (m) where the road leaves it open: stationary roads only."""
        raise ValueError(f"{type(self).__name__} is not a stationary random road (no coherence)")


def is_road(x) -> bool:
    """True for a :class:`Road` (argument validation)."""
    return isinstance(x, Road)


def is_stationary(road) -> bool:
    """True for a stationary random road, the frequency domain's input."""
    return isinstance(road, Road) and road.stationary


def is_random(road) -> bool:
    """True for a road whose realisation needs a PRNG key."""
    return isinstance(road, Road) and road.random


def road_label(road) -> str:
    """The road's short name (:meth:`Road.label`), its type's name for anything else."""
    return road.label() if isinstance(road, Road) else type(road).__name__


def file_label(source: str) -> str:
    """Short name of a road read from ``source``: the file's name."""
    return os.path.basename(source)


def check_value(name: str, value, rule: str, unit: str) -> None:
    """Raise ValueError if a concrete value (scalar or batch) breaks ``rule`` ("pos"/"nonneg")."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=float)
    ok = np.isfinite(arr) & ((arr > 0) if rule == "pos" else (arr >= 0))
    if not np.all(ok):
        bad = float(arr[~ok].ravel()[0])
        op = ">" if rule == "pos" else ">="
        raise ValueError(f"{name} must be {op} 0 {unit} and finite, got {bad!r}".replace("  ", " "))
