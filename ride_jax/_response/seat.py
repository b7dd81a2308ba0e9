"""The occupied seat: floor-to-seat transmissibility, its resonance and the SEAT value.

The driver chain (head, body, seat mass) hangs off one point of the body, the seat attachment
point ("floor", channel ``floor_acc``). Whatever the road does, the seat mass moves in response to
that point only, so the ratio ``seat_acc / floor_acc`` is a property of the chain alone:

    T(f) = (k_seat + j w c_seat) [Z_cc(w)^-1]_seat,seat,   Z_cc = K_cc - w^2 M_cc + j w C_cc

with ``K_cc``, ``C_cc``, ``M_cc`` the 3x3 driver-chain block of the assembled model (the seat
element's stiffness on its diagonal). The undamped "seat" mode of :func:`ride_jax.modes` (9.43 Hz
for the paper's vehicle) is the 7.7 kg seat pan bouncing between its two springs; the occupied
seat, carrying the 63 kg body, resonates near 1.5 Hz, and that is the peak of ``|T|``, the
amplification Griffin's 0.5-4 Hz rule is about.

The SEAT value (ISO 10326-1, Seat Effective Amplitude Transmissibility) is the Wk-weighted r.m.s.
acceleration on the seat over the same at the floor, for the road at hand: below 1 the seat
isolates, above 1 it amplifies.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._comfort.weighting import check_frequencies
from .._model.assembly import Model, as_model, layout, refuse_invalid
from .._road.roads import ISO8608Road, is_stationary
from .._vehicle.vehicle import Vehicle
from .frequency import GRID, Grid, _abs2, _reciprocal, stationary_rms

__all__ = [
    "SeatMetrics",
    "apparent_mass",
    "seat_factor",
    "seat_metrics",
    "seat_resonance",
    "seat_transmissibility",
]

# Where the resonance is looked for: a log grid, then Newton steps on ln|T|^2 in ln f.
_SEARCH_HZ = (0.1, 40.0)
_SEARCH_POINTS = 241
_NEWTON_STEPS = 8


def _chain_response(
    model: Model, freq_hz: jax.Array, occupant: str = "driver", *, eliminate: bool = False
) -> jax.Array:
    """Complex ``seat / floor`` at ``freq_hz`` (any shape), from the model's chain block.

    ``occupant`` names the chain (``"driver"``: DOFs 0-2 for the paper's body, plus the middle
    segments of a biodynamic one; an extra occupant's own DOFs, ``Model.layout``).
    ``eliminate``: ``[Z^-1]_seat,seat`` as one over the seat's last pivot (:func:`_last_pivot`),
    elementwise over the frequencies, instead of LAPACK's solve per frequency: with it for the
    241-point search, the resonance ran 8-10x faster. Its derivatives compile into larger
    programs than the solve's (the Newton steps differentiate it twice: 2.8 -> 7.0 s for the
    resonance's gradient on jaxlib 0.9.2), so the resonance's derivative
    (:func:`_resonance`, ``eliminate_newton=False``) keeps the solve.
    """
    numerator, z, seat = _chain_block(model, freq_hz, occupant)
    if eliminate:
        return numerator * _reciprocal(_last_pivot(z, seat))
    rhs = jnp.zeros((z.shape[-1],), dtype=complex).at[seat].set(1.0)
    col = jnp.linalg.solve(z, jnp.broadcast_to(rhs, z.shape[:-1])[..., None])[..., 0]
    return numerator * col[..., seat]


def _chain_block(model: Model, freq_hz: jax.Array, occupant: str):
    """``(k_seat + j w c_seat, Z_cc, the seat's index in it)`` at ``freq_hz``: the seat
    element's dynamic stiffness and the chain's dynamic stiffness block (..., n, n)."""
    chain = model.layout.chain(occupant)
    block = np.array(chain.dofs)  # body segments, then the seat mass (last)
    M, C, K = (a[np.ix_(block, block)] for a in model.matrices[:3])
    w = 2 * jnp.pi * jnp.asarray(freq_hz, dtype=float)[..., None, None]
    z = K - w**2 * M + 1j * w * C
    seat = int(np.flatnonzero(block == chain.dofs[-1])[0])
    k, c = model.elements.k[chain.elements[-1]], model.elements.c[chain.elements[-1]]
    return k + 1j * w[..., 0, 0] * c, z, seat


def _gain_squared(model: Model, freq_hz: jax.Array, occupant: str = "driver") -> jax.Array:
    """``|seat / floor|^2`` by elimination, in real arithmetic after the pivot: the resonance
    search's grid, where only the maximum's place counts."""
    numerator, z, seat = _chain_block(model, freq_hz, occupant)
    return _abs2(numerator) / _abs2(_last_pivot(z, seat))


def _last_pivot(z: jax.Array, last: int) -> jax.Array:
    """``1 / [Z^-1]_last,last`` of small matrices ``z`` (..., n, n): the pivot left when every
    other row is eliminated first (Gaussian elimination without pivoting, as the stationary
    response's sparse solve; unrolled over the static n, elementwise over the batch; each
    pivot's reciprocal by one real division, ``_reciprocal``)."""
    n = z.shape[-1]
    order = [i for i in range(n) if i != last] + [last]
    a = {(i, j): z[..., i, j] for i in range(n) for j in range(n)}
    for step, k in enumerate(order[:-1]):
        rest = order[step + 1 :]
        inv = _reciprocal(a[(k, k)])
        for i in rest:
            factor = a[(i, k)] * inv
            for j in rest:
                a[(i, j)] = a[(i, j)] - factor * a[(k, j)]
    return a[(last, last)]


@functools.partial(jax.jit, static_argnames=("occupant",))
def _transmissibility_jit(vehicle, freq_hz, occupant="driver"):
    return jnp.abs(_chain_response(as_model(vehicle), freq_hz, occupant))


def seat_transmissibility(
    vehicle: Vehicle | Model, freq_hz, *, occupant: str = "driver"
) -> jax.Array:
    """Floor-to-seat transmissibility ``|seat_acc / floor_acc|`` of the occupied seat.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` or its :class:`~ride_jax.Model`
            (``jax.vmap`` for a batch).
        freq_hz: frequencies, Hz, any shape, finite and >= 0.
        occupant: ``"driver"`` or the name of an extra occupant (its own seat and body; static).

    Returns:
        real array of ``freq_hz``'s shape (dimensionless; 1 at 0 Hz). The same for every road
        input: the seat moves in response to its attachment point only.

    Raises:
        ValueError: for a negative or non-finite frequency.
    """
    check_frequencies(freq_hz)
    _check_occupant(vehicle, occupant)
    t = _transmissibility_jit(vehicle, jnp.asarray(freq_hz, dtype=float), occupant)
    return refuse_invalid(vehicle, t, "seat_transmissibility")


@functools.partial(jax.jit, static_argnames=("occupant",))
def _apparent_mass_jit(vehicle, freq_hz, occupant="driver"):
    model = as_model(vehicle)
    chain = model.layout.chain(occupant)
    body, seat = np.array(chain.dofs[:-1]), chain.dofs[-1]
    M, C, K = model.matrices[:3]
    w = 2 * jnp.pi * jnp.asarray(freq_hz, dtype=float)[..., None, None]
    z = K[np.ix_(body, body)] - w**2 * M[np.ix_(body, body)] + 1j * w * C[np.ix_(body, body)]
    # The seat pan moves as a rigid base with unit displacement: Z_bb q_b = -Z_bs.
    z_bs = K[body, seat] + 1j * w[..., 0] * C[body, seat]
    q = jnp.linalg.solve(z, -z_bs[..., None])[..., 0]
    # The seat pan's force on the body is sum(m_i a_i); over the pan's acceleration -w^2 * 1.
    return jnp.sum(jnp.diagonal(M)[body] * q, axis=-1)


def apparent_mass(vehicle: Vehicle | Model, freq_hz, *, occupant: str = "driver") -> jax.Array:
    """Driving-point apparent mass of an occupant's body on a rigidly moved seat pan (ISO 5982).

    The body chain of the assembled model, its seat pan shaken vertically: ``F / a`` with ``F``
    the force the pan exerts on the body and ``a`` the pan's acceleration. At 0 Hz it is the
    body mass on the seat (68.5 kg for the paper's chain, 55.2 kg for Boileau-Rakheja).

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` or its :class:`~ride_jax.Model`.
        freq_hz: frequencies, Hz, any shape, finite and >= 0.
        occupant: ``"driver"`` or the name of an extra occupant (static).

    Returns:
        complex array of ``freq_hz``'s shape, kg (``abs`` for the modulus).

    Raises:
        ValueError: for a bad frequency or an unknown occupant.
    """
    check_frequencies(freq_hz)
    _check_occupant(vehicle, occupant)
    m = _apparent_mass_jit(vehicle, jnp.asarray(freq_hz, dtype=float), occupant)
    return refuse_invalid(vehicle, m, "apparent_mass")


def _log_gain(model: Model, x: jax.Array, occupant: str = "driver", eliminate: bool = False):
    return jnp.log(jnp.abs(_chain_response(model, jnp.exp(x), occupant, eliminate=eliminate)) ** 2)


def _resonance(
    model: Model, occupant: str = "driver", eliminate_newton: bool = False
) -> tuple[jax.Array, jax.Array]:
    """``(frequency Hz, peak |T|)``: grid maximum, then Newton steps on d ln|T|^2 / d ln f = 0.

    The start is a stop-gradient; the Newton steps carry the derivative of the converged peak
    (implicit function theorem), so the result is differentiable in every vehicle field.
    ``eliminate_newton`` (static): the Newton steps and the peak also take ``T`` by elimination
    (:func:`_chain_response`), elementwise, instead of LAPACK's solve: for a table's value
    (a sweep's columns, not differentiated), where the solve's batched 3 x 3 calls under
    ``vmap`` cost more than the rest of the search; equal to round-off.
    """
    grid = np.linspace(np.log(_SEARCH_HZ[0]), np.log(_SEARCH_HZ[1]), _SEARCH_POINTS)
    gain = _gain_squared(model, jnp.exp(jnp.asarray(grid)), occupant)  # no derivative
    step = grid[1] - grid[0]
    x0 = jax.lax.stop_gradient(jnp.asarray(grid)[jnp.argmax(gain)])

    def slope(x):  # d ln|T|^2 / d ln f, forward mode (a scalar in, a scalar out)
        def gain(y):
            return _log_gain(model, y, occupant, eliminate=eliminate_newton)

        return jax.jvp(gain, (x,), (jnp.ones_like(x),))[1]

    def newton(x, _):
        # Forward over forward rather than reverse over reverse: in the sweep's chunks 9 %
        # faster, its gradient 15 %, and 1.1-1.6 s less to compile (jaxlib 0.9.2;
        # BENCHMARKS.md, 2026-12-17, eighth session).
        g1, g2 = jax.jvp(slope, (x,), (jnp.ones_like(x),))
        # Only a step towards a maximum (g2 < 0), no longer than one grid cell.
        dx = jnp.where(g2 < 0, -g1 / jnp.where(g2 < 0, g2, -1.0), 0.0)
        return x + jnp.clip(dx, -step, step), None

    x, _ = jax.lax.scan(newton, x0, None, length=_NEWTON_STEPS)
    f = jnp.exp(x)
    return f, jnp.abs(_chain_response(model, f, occupant, eliminate=eliminate_newton))


@functools.partial(jax.jit, static_argnames=("occupant",))
def resonance_jit(vehicle, occupant="driver"):
    return _resonance(as_model(vehicle), occupant)


def table_resonance(model: Model) -> tuple[jax.Array, jax.Array]:
    """The driver's :func:`seat_resonance` of an assembled model for a table's value: the Newton
    steps by elimination too (``_resonance``'s ``eliminate_newton``); plain jnp (vmap)."""
    return _resonance(model, "driver", eliminate_newton=True)


def seat_resonance(
    vehicle: Vehicle | Model, *, occupant: str = "driver"
) -> tuple[jax.Array, jax.Array]:
    """The occupied-seat resonance: frequency and height of the transmissibility peak.

    Found on a log grid of 0.1-40 Hz and refined by Newton steps on ``d ln|T|^2 / d ln f = 0``;
    jit-compiled, vmappable and differentiable (the derivative of the converged peak).

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` or its :class:`~ride_jax.Model`.
        occupant: ``"driver"`` or the name of an extra occupant (static).

    Returns:
        ``(frequency_hz, transmissibility_peak)``, scalars (Hz, dimensionless). NaN for an invalid
        traced design.
    """
    _check_occupant(vehicle, occupant)
    return refuse_invalid(vehicle, resonance_jit(vehicle, occupant), "seat_resonance")


def _check_occupant(vehicle, occupant: str) -> None:
    layout(vehicle).chain(occupant)  # ValueError naming the occupants for an unknown name


def _check(road, speed) -> None:
    if not is_stationary(road):
        raise ValueError(
            f"the SEAT value on a random road needs an ISO8608Road, got {type(road).__name__}; "
            "for another road take the ratio of weighted_rms of simulated seat_acc and floor_acc"
        )


def seat_factor(
    vehicle: Vehicle | Model, road: ISO8608Road, *, speed, grid: Grid = GRID
) -> jax.Array:
    """SEAT value (ISO 10326-1): Wk-weighted r.m.s. seat over floor acceleration on a road.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle` or its :class:`~ride_jax.Model`.
        road: :class:`~ride_jax.ISO8608Road`; speed: m/s (> 0); grid: quadrature (static).

    Returns:
        scalar, dimensionless (< 1: the seat isolates; > 1: it amplifies).

    Raises:
        ValueError: for a non-ISO-8608 road or a bad speed.
    """
    _check(road, speed)
    aw = stationary_rms(
        vehicle, road, speed=speed, channels=("seat_acc", "floor_acc"), weightings="Wk", grid=grid
    )
    return aw[0] / aw[1]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SeatMetrics:
    """The occupied seat on one road (leading batch axes under vmap).

    Attributes:
        resonance_hz: occupied-seat resonance (peak of the floor-to-seat transmissibility), Hz.
        transmissibility_peak: ``|seat_acc / floor_acc|`` at that frequency.
        seat_aw: Wk-weighted r.m.s. seat acceleration, m/s^2.
        floor_aw: Wk-weighted r.m.s. acceleration of the seat attachment point, m/s^2.
        seat_factor: SEAT value, ``seat_aw / floor_aw``.
    """

    resonance_hz: jax.Array
    transmissibility_peak: jax.Array
    seat_aw: jax.Array
    floor_aw: jax.Array
    seat_factor: jax.Array


def _seat_metrics(model: Model, road, speed, grid) -> SeatMetrics:
    from .frequency import channel_index, model_stationary_rms

    f, peak = _resonance(model)
    idx = channel_index(("seat_acc", "floor_acc"))
    aw = model_stationary_rms(model, road, speed, idx, ("Wk", "Wk"), grid)
    return SeatMetrics(f, peak, aw[0], aw[1], aw[0] / aw[1])


@functools.partial(jax.jit, static_argnames=("grid",))
def _seat_metrics_jit(vehicle, road, speed, grid):
    return _seat_metrics(as_model(vehicle), road, speed, grid)


def seat_metrics(
    vehicle: Vehicle | Model, road: ISO8608Road, *, speed, grid: Grid = GRID
) -> SeatMetrics:
    """Resonance, transmissibility peak, seat and floor a_w and SEAT in one compiled call.

    Arguments and errors as :func:`seat_factor`. Returns :class:`SeatMetrics`.
    """
    _check(road, speed)
    from .._checks import check_positive

    check_positive("speed", speed, "m/s")
    m = _seat_metrics_jit(vehicle, road, jnp.asarray(speed, dtype=float), grid)
    return refuse_invalid(vehicle, m, "seat_metrics")
