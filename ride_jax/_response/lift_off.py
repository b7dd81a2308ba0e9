"""Where the linear model stops being true: tyre lift-off and suspension travel.

The linear tyre pushes and pulls alike. The real one only pushes: when the dynamic tyre load
(compression positive) falls below minus the static load, the wheel leaves the road, and a linear
answer that keeps it "glued" is optimistic (for the real answer, the nonlinear model with
``tyre_lift_off = True``). Likewise a suspension has a working space: beyond it the bump or rebound
stop acts.

Frequency domain (stationary Gaussian response on an ISO 8608 road): with ``sigma`` the r.m.s.
dynamic tyre load and ``F0`` the static load, the probability that the tyre is in tension is

    P(lift-off) = P(F_dyn < -F0) = Phi(-F0 / sigma) = Phi(-1 / ratio),   ratio = sigma / F0

and the probability that the suspension deflection exceeds a working space ``travel`` either way
is ``P(|x| > travel) = 2 Phi(-travel / sigma_x)``. Time domain: the fraction of samples in tension
and the least tyre load (:func:`lift_off_fraction`, :func:`min_tyre_load`).

A warning threshold of 0.1 % (:data:`LIFT_OFF_WARNING`) is what the command line uses.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

from .._checks import check_positive

__all__ = [
    "LIFT_OFF_WARNING",
    "lift_off_fraction",
    "lift_off_probability",
    "lift_off_warning",
    "min_tyre_load",
    "travel_exceedance_probability",
]

LIFT_OFF_WARNING = 1e-3  # fraction of time in tension above which the CLI warns (0.1 %)


def lift_off_probability(tyre_load_ratio) -> jax.Array:
    """Gaussian probability that a tyre is in tension: ``Phi(-1 / ratio)``.

    Arguments:
        tyre_load_ratio: r.m.s. dynamic tyre force / static tyre load, any shape (>= 0), e.g.
            :attr:`ride_jax.RideMetrics.tyre_load_ratio` (4,) per corner.

    Returns:
        probability in [0, 0.5], the shape of ``tyre_load_ratio`` (0 for a ratio of 0). Jit-able,
        vmappable, differentiable.
    """
    return _lift_off_probability(tyre_load_ratio)


@jax.jit  # one program, not the ~10 of an eager ndtr
def _lift_off_probability(tyre_load_ratio) -> jax.Array:
    r = jnp.asarray(tyre_load_ratio, dtype=float)
    safe = jnp.where(r > 0, r, 1.0)
    return jnp.where(r > 0, ndtr(-1.0 / safe), 0.0)


def travel_exceedance_probability(susp_defl_rms, travel) -> jax.Array:
    """Gaussian probability that ``|suspension deflection|`` exceeds ``travel``: ``2 Phi(-travel /
    rms)``.

    Arguments:
        susp_defl_rms: r.m.s. suspension deflection, m, any shape (>= 0).
        travel: the working space each way from static, m (> 0), broadcast against it.

    Returns:
        probability in [0, 1], the broadcast shape. Jit-able, vmappable, differentiable.

    Raises:
        ValueError: for a concrete travel that is not > 0 and finite.
    """
    check_positive("travel", travel, "m")
    return _travel_exceedance_probability(susp_defl_rms, travel)


@jax.jit
def _travel_exceedance_probability(susp_defl_rms, travel) -> jax.Array:
    s = jnp.asarray(susp_defl_rms, dtype=float)
    safe = jnp.where(s > 0, s, 1.0)
    return jnp.where(s > 0, 2.0 * ndtr(-jnp.asarray(travel, dtype=float) / safe), 0.0)


def _forces(tyre_force, static_load) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(tyre_force, dtype=float)
    f0 = np.asarray(static_load, dtype=float)
    if f.ndim != 2 or f.shape[-1] != f0.shape[-1] or f0.ndim != 1:
        raise ValueError(
            f"tyre_force must be (n, 4) samples and static_load (4,), got {f.shape} and {f0.shape}"
        )
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(f0) & (f0 > 0))):
        raise ValueError("tyre_force must be finite and static_load > 0 N and finite")
    return f, f0


def lift_off_fraction(tyre_force, static_load) -> np.ndarray:
    """Fraction of time a linear tyre is in tension (its total load below zero), per corner.

    Arguments:
        tyre_force: (n, n_corners) dynamic tyre force samples, N, compression positive (the
            ``tyre_force_1..4`` channels of :func:`ride_jax.simulate`).
        static_load: (n_corners,) static tyre load, N (``static_equilibrium(v).tyre_load``).

    Returns:
        (n_corners,) fractions in [0, 1].

    Raises:
        ValueError: for mismatched shapes, non-finite samples or a static load <= 0.
    """
    f, f0 = _forces(tyre_force, static_load)
    return np.mean(f0 + f < 0.0, axis=0)


def min_tyre_load(tyre_force, static_load) -> np.ndarray:
    """Least total tyre load (static + dynamic), N, per corner; negative means tension.

    Arguments and errors as :func:`lift_off_fraction`. Returns (n_corners,).
    """
    f, f0 = _forces(tyre_force, static_load)
    return f0 + np.min(f, axis=0)


def lift_off_warning(fractions, *, what: str = "time", linear: bool = True) -> str | None:
    """One warning line when any corner's lift-off exceeds 0.1 %, else None.

    Arguments:
        fractions: per-corner probabilities or time fractions (4,).
        what: ``"time"`` (a simulated fraction) or ``"probability"`` (Gaussian estimate).
        linear: the answer is the linear model's; False for the nonlinear model run without
            ``tyre_lift_off`` (stops, damper tables or semi-active damping, but a tyre that
            pulls): the line then names the tyre, not the linear model.
    """
    p = np.asarray(fractions, dtype=float)
    if not np.any(p > LIFT_OFF_WARNING):
        return None
    worst = int(np.argmax(p))
    amount = (
        f"{100 * p[worst]:.3g} % of the time"
        if what == "time"
        else f"with probability {100 * p[worst]:.3g} %"
    )
    if not linear:
        return (
            f"warning: the tyre is in tension {amount} at corner {worst + 1} (over 0.1 %): the "
            "wheel would leave the road, which this run's tyre (tyre_lift_off = false) does not "
            "allow, so the answer is optimistic; set tyre_lift_off = true"
        )
    return (
        f"warning: the linear tyre is in tension {amount} at corner "
        f"{worst + 1} (over 0.1 %): the wheel would leave the road and this linear answer is "
        "optimistic; run the nonlinear model with tyre_lift_off = true"
    )
