"""Time-domain simulation: exact discretisation of the linear model, stepped with ``lax.scan``.

The road input ``u`` (4 wheels) is taken linear between samples (first-order hold), so the road
velocity ``u'`` is constant over each step and the state ``x = [q, q']`` obeys exactly

    x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1},

with ``Phi``, ``G0`` and ``G1`` read off one matrix exponential of an augmented matrix (no
Runge-Kutta or Euler error; the only approximation is the hold on the road between samples).
Outputs are ``y_k = C x_k + D_u u_k + D_v u'_k`` with ``u'_k`` the central difference of the
road at ``t_k`` (``D_v`` is zero without tyre damping).

Two steppers give the same numbers to round-off:

- ``"dense"``: the 20 x 20 recursion above. Differentiable with ``jax.grad`` in every vehicle
  field; the reference path.
- ``"modal"``: the same recursion in the real block-diagonal (2 x 2 blocks) eigenbasis of ``A``,
  taken ``BLOCK_STEPS`` steps at a time as matrix products (see :func:`_block_metrics`): the
  road is the same for every design, so the input-driven part of all designs and blocks is one
  GEMM, and only a short scan over blocks carries the state. Used by :func:`simulate_metrics`;
  its gradient is the dense path's (a custom VJP), so it never differentiates eigenvectors.

The vehicle starts in static equilibrium on the road height under its wheels at ``t = 0``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import _programs
from .._checks import (
    MAX_HISTORY_BYTES,
    check_channels,
    check_history_bytes,
    check_positive,
    check_scalar,
    is_concrete,
)
from .._model.assembly import Model, as_model, assemble, channel_names, layout, refuse_invalid
from .._road.crg import crg_for_vehicle
from .._road.roads import Road
from .._road.wheel_inputs import (
    check_key,
    check_road_covers,
    prepare_road,
    road_grid,
    sample_wheel_inputs,
)
from .._vehicle.vehicle import FIELD_NAMES, PER_CORNER, Vehicle
from .nonlinear import (
    CoarseStepWarning,
    coarse_step_message,
    is_nonlinear,
    simulate_metrics_nonlinear,
    simulate_nonlinear,
)

__all__ = [
    "Discrete",
    "Response",
    "Metrics",
    "discretise",
    "simulate",
    "simulate_metrics",
]

N_STATE = 20
N_WHEEL = 4
METHODS = ("dense", "modal")
# Scaling-and-squaring limit of discretise's matrix exponential (JAX's default is 16). Balancing
# removes the omega^2-versus-omega scale of positions and velocities, but not a large diagonal:
# a 1e-6 kg seat's c_seat / m_seat dt ~ 1e6 needs 19 squarings. 24 cover ||Z||_1 up to ~9e7;
# beyond, the result is NaN and reported. Under vmap every design pays every squaring (lax.cond
# becomes a select), so the limit is not set higher than legal stiff designs need.
MAX_SQUARINGS = 24


class Discrete(NamedTuple):
    """Exact first-order-hold discretisation of one vehicle at step ``dt``.

    ``x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}``; ``y_k = C x_k + D_u u_k + D_v u'_k``.
    Shapes: ``Phi`` (20, 20), ``G0``, ``G1`` (20, 4), ``C`` (n_channels, 20), ``D_u``, ``D_v``
    (n_channels, 4); outputs in :data:`ride_jax.CHANNELS` order unless chosen.
    """

    Phi: jax.Array
    G0: jax.Array
    G1: jax.Array
    C: jax.Array
    D_u: jax.Array
    D_v: jax.Array


def discretise(vehicle: Vehicle | Model, dt, channels: Sequence[str] | None = None) -> Discrete:
    """Exact discretisation (matrix exponential, first-order hold on the road) of one vehicle.

    Arguments:
        vehicle: a single :class:`Vehicle` or its :class:`~ride_jax.Model`.
        dt: time step, s.
        channels: output names from :data:`ride_jax.CHANNELS` (default: all).

    Returns:
        :class:`Discrete` (NaN for an invalid traced design).
    """
    model = as_model(vehicle)
    ss = model.state_space
    idx = _channel_index(channels, channel_names(model))
    n, m = ss.A.shape[-1], N_WHEEL  # 20 states for the paper's car
    B_u, B_v = ss.B[:, :m], ss.B[:, m:]
    # Augmented state [x, u_k, zeta, du] over sigma = (t - t_k) / dt in [0, 1]:
    # dx/dsigma = dt (A x + B_u (u_k + zeta)) + B_v du, dzeta/dsigma = du (zeta(0) = 0), so that
    # u(t) = u_k + sigma du and u' = du / dt. The top row of expm holds Phi and the input gains.
    Z = jnp.zeros((n + 3 * m, n + 3 * m), dtype=ss.A.dtype)
    Z = Z.at[:n, :n].set(ss.A * dt)
    Z = Z.at[:n, n : n + m].set(B_u * dt)
    Z = Z.at[:n, n + m : n + 2 * m].set(B_u * dt)
    Z = Z.at[:n, n + 2 * m :].set(B_v)
    Z = Z.at[n + m : n + 2 * m, n + 2 * m :].set(jnp.eye(m, dtype=ss.A.dtype))
    E = _expm_balanced(Z)
    Phi, F_hold, F_ramp = E[:n, :n], E[:n, n : n + m], E[:n, n + 2 * m :]
    C = ss.C[idx, :]
    D = ss.D[idx, :]
    return Discrete(Phi, F_hold - F_ramp, F_ramp, C, D[:, :m], D[:, m:])


def _expm_balanced(Z: jax.Array, sweeps: int = 8) -> jax.Array:
    """``expm(Z)`` of a badly scaled matrix: balance, scale and square, undo the balance.

    Stiff but legal designs (a 1 mg seat, a 1e12 N/m tyre) put ``||Z||_1`` near 1e7-1e8:
    positions and velocities differ in scale by omega, and ``A dt`` holds omega^2 dt. JAX's expm
    then needs 22-27 squarings, stops at 16 and returns NaN, and each squaring loses accuracy.
    A diagonal similarity ``D^-1 Z D`` with power-of-2 entries (exact in floating point; the
    Parlett-Reinsch balancing of LAPACK's gebal, all rows at once) brings the norm down to about
    omega dt, so a few squarings suffice, and ``expm(Z) = D expm(D^-1 Z D) D^-1``. ``D`` is a
    stop_gradient: any ``D`` gives the same exponential, so derivatives are unchanged. Beyond
    :data:`MAX_SQUARINGS` squarings the result is NaN (the command line then refuses it).
    """
    d = jnp.ones(Z.shape[-1], dtype=Z.dtype)
    off = 1.0 - jnp.eye(Z.shape[-1], dtype=Z.dtype)
    absZ = jnp.abs(jnp.where(jnp.isfinite(Z), Z, 0.0)) * off
    for _ in range(sweeps):
        Zb = absZ * (d[None, :] / d[:, None])
        col, row = jnp.sum(Zb, axis=0), jnp.sum(Zb, axis=1)
        ratio = jnp.where((col > 0) & (row > 0), row / jnp.where(col > 0, col, 1.0), 1.0)
        d = d * jnp.exp2(jnp.round(0.5 * jnp.log2(ratio)))
    d = jax.lax.stop_gradient(d)
    Eb = jax.scipy.linalg.expm(Z * (d[None, :] / d[:, None]), max_squarings=MAX_SQUARINGS)
    return Eb * (d[:, None] / d[None, :])


def _channel_index(channels: Sequence[str] | None, names: tuple[str, ...]) -> np.ndarray:
    if channels is None:
        return np.arange(len(names))
    return np.array([names.index(c) for c in channels], dtype=int)


def _check_channels(channels, vehicle) -> tuple[str, ...]:
    # A vehicle with extra occupants also has their "@name" channels (ride_jax.channel_names).
    return check_channels(channels, channel_names(vehicle))


def _static_state(model: Model, u0: jax.Array) -> jax.Array:
    """State [q, 0] of static equilibrium on road heights ``u0`` (4,)."""
    mats = model.matrices
    q0 = jnp.linalg.solve(mats.K, mats.K_road @ u0)
    return jnp.concatenate([q0, jnp.zeros_like(q0)])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Response:
    """Time histories of one simulation (or of a batch: leading axes on every array).

    Attributes:
        t: (n,) times, s.
        channels: dict of channel name (see :data:`ride_jax.CHANNELS`, SI units) to array
            (..., n); ``response["seat_acc"]`` is a shortcut.
        road: (..., n, 4) road height under each wheel, m (corners 1 FL, 2 FR, 3 RR, 4 RL).
    """

    t: jax.Array
    channels: dict[str, jax.Array]
    road: jax.Array

    def __getitem__(self, name: str) -> jax.Array:
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError(
                f"channel {name!r} not in this response; it has {', '.join(self.channels)}"
            ) from None

    @property
    def names(self) -> tuple[str, ...]:
        """Channel names held, in order."""
        return tuple(self.channels)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Metrics:
    """Streaming statistics of chosen channels over ``t >= t_start``.

    Attributes:
        rms: dict channel -> r.m.s. value (batch shape), channel units.
        peak: dict channel -> max |y| (batch shape), channel units.
    """

    rms: dict[str, jax.Array]
    peak: dict[str, jax.Array]

    def __getitem__(self, name: str) -> tuple[jax.Array, jax.Array]:
        """``(rms, peak)`` of one channel."""
        return self.rms[name], self.peak[name]


# --- checks at the boundary ----------------------------------------------------------------------


def _n_samples(duration: float, dt: float) -> int:
    """Number of samples t_k = k dt, k = 0..n-1, with t_{n-1} <= duration."""
    return int(math.floor(duration / dt * (1 + 1e-12))) + 1


def _check_run(vehicle, road, speed, duration, dt, key, method) -> tuple[float, float, int]:
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a ride_jax.Vehicle, got {type(vehicle).__name__}")
    dt = check_scalar("dt", dt, "pos", "s")
    duration = check_scalar("duration", duration, "pos", "s")
    check_positive("speed", speed, "m/s")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    check_key(road, key)
    n = _n_samples(duration, dt)
    if n < 2:
        raise ValueError(f"duration must be >= dt, got duration={duration!r} s, dt={dt!r} s")
    check_road_covers(road, vehicle.wheelbase, speed, (n - 1) * dt)
    return dt, duration, n


def _flatten(vehicle: Vehicle) -> tuple[Vehicle, tuple[int, ...]]:
    """A batch of any shape as one leading axis (a single vehicle gets a batch of 1)."""
    leads = {
        name: jnp.shape(getattr(vehicle, name))[: -1 if name in PER_CORNER else None]
        for name in FIELD_NAMES
    }
    shape = tuple(np.broadcast_shapes(*leads.values()))
    size = int(np.prod(shape)) if shape else 1
    fields = {}
    for name in FIELD_NAMES:
        x = jnp.asarray(getattr(vehicle, name))
        core = (4,) if name in PER_CORNER else ()
        fields[name] = jnp.broadcast_to(x, (*shape, *core)).reshape(size, *core)
    # Extra occupants: chain fields (m_body, k_body, c_body) have one trailing axis.
    occupants = tuple(
        jax.tree.map(lambda x: x.reshape(size, *x.shape[len(shape) :]), o.broadcast_to(shape))
        for o in vehicle.occupants
    )
    leaves = [fields[n] for n in FIELD_NAMES] + jax.tree.leaves(occupants)
    flat = jax.tree.unflatten(jax.tree.structure(vehicle), leaves)
    return flat, shape


def _unflatten(tree, shape: tuple[int, ...]):
    return jax.tree.map(lambda x: x.reshape(*shape, *x.shape[1:]), tree)


def _uniform_wheelbase(flat: Vehicle) -> bool:
    wb = flat.wheelbase
    if not is_concrete(wb):
        return False
    wb = np.asarray(wb)
    return bool(np.all(wb == wb[0]))


# --- road samples ----------------------------------------------------------------------------


def _road_samples_ext(road: Road, wheelbase, speed, dt, n: int):
    """(n + 2, 4) road heights at t_k, k = -1..n (held at the t = 0 value before 0)."""
    t_ext = (jnp.arange(n + 2) - 1.0) * dt
    return sample_wheel_inputs(road, wheelbase, speed, t_ext)


def _road_samples(road: Road, wheelbase, speed, dt, n: int):
    """``(U, U')``: (n, 4) heights at t_k and central-difference velocities (held before 0)."""
    U_ext = _road_samples_ext(road, wheelbase, speed, dt, n)
    return U_ext[1:-1], (U_ext[2:] - U_ext[:-2]) / (2 * dt)


# --- dense stepper ---------------------------------------------------------------------------


def _dense_states(d: Discrete, x0: jax.Array, U: jax.Array, unroll: int) -> jax.Array:
    def step(x, uu):
        u0, u1 = uu
        x1 = d.Phi @ x + d.G0 @ u0 + d.G1 @ u1
        return x1, x1

    _, xs = jax.lax.scan(step, x0, (U[:-1], U[1:]), unroll=unroll)
    return jnp.concatenate([x0[None], xs])


def histories_from_inputs(vehicle, U, Ud, dt, channels, unroll: int = 4) -> jax.Array:
    """(n, c) ``channels`` of one vehicle driven by wheel heights ``U`` and rates ``Ud`` (n, 4),
    starting at rest in static equilibrium on ``U[0]`` (what :func:`simulate` computes on a road;
    ``rj.fit`` drives it with measured wheel inputs)."""
    model = assemble(vehicle)
    d = discretise(model, dt, channels)
    X = _dense_states(d, _static_state(model, U[0]), U, unroll)
    return X @ d.C.T + U @ d.D_u.T + Ud @ d.D_v.T


def _simulate_one(vehicle, road, speed, dt, n, channels, unroll):
    """Histories of one vehicle on a prepared road."""
    U, Ud = _road_samples(road, vehicle.wheelbase, speed, dt, n)
    return histories_from_inputs(vehicle, U, Ud, dt, channels, unroll), U


@partial(jax.jit, static_argnames=("n", "channels", "grid", "unroll"))
def _simulate_jit(flat_vehicle, road, key, speed, dt, *, n, channels, grid, unroll):
    road = prepare_road(road, key, grid)
    Y, U = jax.vmap(lambda v: _simulate_one(v, road, speed, dt, n, channels, unroll))(flat_vehicle)
    return jnp.arange(n) * dt, Y, U


def _warn_coarse(vehicle, dt) -> None:
    """Warn where ``dt > 1 / (10 f_max)`` (:func:`coarse_step_message`): a warning, not an
    error, given once the input has passed its checks (bad input is an error without a warning
    before it)."""
    coarse = coarse_step_message(vehicle, dt)
    if coarse is not None:
        warnings.warn(coarse, CoarseStepWarning, stacklevel=3)


def simulate(
    vehicle: Vehicle,
    road: Road,
    *,
    speed,
    duration: float,
    dt: float,
    key: jax.Array | None = None,
    channels: Sequence[str] | None = None,
    max_bytes: float = MAX_HISTORY_BYTES,
    unroll: int = 4,
) -> Response:
    """Simulate the vehicle on a road and return the time histories.

    Arguments:
        vehicle: a :class:`Vehicle`, or a batch of them (leading axes on every leaf; the
            response gets the same leading axes).
        road: :class:`SineRoad`, :class:`ISO8608Road`, :class:`EventRoad`,
            :class:`ProfileRoad` or :class:`CRGRoad` (one without ``half_track`` is driven at
            the vehicle's; a batch must share one).
        speed: forward speed, m/s (> 0).
        duration: simulated time, s (> 0); samples ``t_k = k dt`` up to ``duration``.
        dt: time step, s (> 0).
        key: JAX PRNG key, required for an ISO 8608 road (the same key gives the same road).
        channels: names from :data:`ride_jax.CHANNELS` to keep (default: all). A vehicle with
            nonlinear elements is integrated by ``ride_jax._response.nonlinear`` and may also name
            :data:`ride_jax.NONLINEAR_CHANNELS` (default then: both sets).
        max_bytes: refuse a request whose stored history would exceed this many bytes.
        unroll: time steps per ``lax.scan`` iteration (speed only, not the result).

    Returns:
        :class:`Response` with ``t`` (n,), ``channels`` (..., n) and ``road`` (..., n, 4).

    Raises:
        ValueError: for dt, duration or speed <= 0, an unknown channel, a missing key, a profile
            shorter than the run, or a history larger than ``max_bytes`` (use
            :func:`simulate_metrics` to stream r.m.s. and peak values instead).

    Warns:
        CoarseStepWarning: where ``dt`` gives the model's fastest mode fewer than 10 samples a
            period (``dt > 1 / (10 f_max)``, docs/guides/responses.md).

    Compiles once per (batch size, number of samples, channels, road type); ``jax.vmap`` and
    ``jax.grad`` compose with it.
    """
    road = crg_for_vehicle(road, vehicle)  # a CRG road's tyres: the vehicle's track
    if is_nonlinear(vehicle):  # bump/rebound stops, lift-off, damper tables, semi-active
        run = dict(speed=speed, duration=duration, dt=dt, key=key, channels=channels)
        t, ys, u = simulate_nonlinear(vehicle, road, **run, max_bytes=max_bytes)
        _warn_coarse(vehicle, dt)  # after simulate_nonlinear's checks, as below
        return Response(t=t, channels=ys, road=u)
    dt, duration, n = _check_run(vehicle, road, speed, duration, dt, key, "dense")
    channels = _check_channels(channels, vehicle)
    flat, shape = _flatten(vehicle)
    size = flat.m_sprung.shape[0]
    itemsize = jnp.zeros((), dtype=float).dtype.itemsize
    need = size * n * (len(channels) + 2 * N_WHEEL + 2 * layout(vehicle).n_dof) * itemsize
    check_history_bytes(
        need,
        max_bytes,
        f"batch {size} x {n} samples x {len(channels)} channels",
        "use ride_jax.simulate_metrics for streaming r.m.s. and peak values, fewer channels, "
        "a shorter duration, a larger dt, or raise max_bytes",
    )
    grid = road_grid(road, flat.wheelbase, speed, (n - 1) * dt, dt)
    _warn_coarse(vehicle, dt)  # after the checks
    key = jnp.zeros((2,), dtype=jnp.uint32) if key is None else key
    # Concrete inputs with the compilation cache on: traced once per machine.
    static = dict(n=n, channels=channels, grid=grid, unroll=unroll)
    fingerprint = ["simulate", n, list(channels), None if grid is None else list(grid), unroll]
    t, Y, U = _programs.call(
        _simulate_jit, (flat, road, key, speed, dt), static, fingerprint=fingerprint
    )
    Y = _unflatten(Y, shape)
    U = _unflatten(U, shape)
    response = Response(t=t, channels={c: Y[..., i] for i, c in enumerate(channels)}, road=U)
    return refuse_invalid(vehicle, response, "simulate")


# --- streaming metrics -------------------------------------------------------------------------


def _dense_metrics_one(vehicle, road, speed, dt, t_start, n, channels, unroll):
    """Sum of squares, peak |y| and sample count of one vehicle, accumulated in the scan."""
    model = assemble(vehicle)
    U, Ud = _road_samples(road, vehicle.wheelbase, speed, dt, n)
    d = discretise(model, dt, channels)
    mask = (jnp.arange(n) * dt >= t_start - 1e-9 * dt).astype(U.dtype)
    U_next = jnp.concatenate([U[1:], U[-1:]])

    def step(carry, inp):
        x, ss, pk = carry
        u0, u1, ud, w = inp
        y = d.C @ x + d.D_u @ u0 + d.D_v @ ud
        ss = ss + w * y * y
        pk = jnp.maximum(pk, w * jnp.abs(y))
        return (d.Phi @ x + d.G0 @ u0 + d.G1 @ u1, ss, pk), None

    zeros = jnp.zeros(len(channels), dtype=U.dtype)
    carry0 = (_static_state(model, U[0]), zeros, zeros)
    (_, ss, pk), _ = jax.lax.scan(step, carry0, (U, U_next, Ud, mask), unroll=unroll)
    return ss, pk


def _real_modal_basis(A: jax.Array) -> jax.Array:
    """Real basis T (n, n) in which A is block diagonal with 2 x 2 blocks.

    LAPACK returns complex eigenvalues as consecutive conjugate pairs; a stable sort moves the
    real ones (overdamped modes, an even number) to the end, where they pair up.
    """
    lam, V = jnp.linalg.eig(A)
    order = jnp.argsort((jnp.imag(lam) == 0).astype(jnp.int32), stable=True)
    lam, V = lam[order], V[:, order]
    first, second = V[:, 0::2], V[:, 1::2]
    complex_pair = jnp.imag(lam[0::2]) != 0
    col_b = jnp.where(complex_pair[None, :], jnp.imag(first), jnp.real(second))
    T = jnp.stack([jnp.real(first), col_b], axis=-1).reshape(A.shape)
    return T


class _Modal(NamedTuple):
    """Per-design modal coefficients (see :func:`_modal_one`); a batch adds a leading axis."""

    P: jax.Array  # (nh, 2, 2): the 2 x 2 blocks of Phi in the modal basis
    H: jax.Array  # (nh, 2, m): input gain of the shifted state on u_k
    Cm: jax.Array  # (n_ch, nh, 2): output gains on the shifted state
    E: jax.Array  # (n_ch, m): output gain on u_k
    Dv: jax.Array  # (n_ch, m): output gain on u'_k
    s0: jax.Array  # (nh, 2): initial shifted state


def _modal_one(vehicle: Vehicle, dt, channels, u0):
    """Modal form of one design: the dense recursion, changed to the block eigenbasis.

    With xi = T^-1 x and the shifted state s_k = xi_k - H1 u_k (which removes u_{k+1} from the
    update): s_{k+1} = P s_k + (P H1 + H0) u_k and y_k = C T s_k + (C T H1 + D_u) u_k + D_v u'_k.
    """
    model = assemble(vehicle)
    d = discretise(model, dt, channels)
    n = d.Phi.shape[0]
    nh = n // 2
    T = _real_modal_basis(model.state_space.A)
    T_inv = jnp.linalg.inv(T)
    P_full = T_inv @ d.Phi @ T
    blocks = jnp.stack([P_full[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] for i in range(nh)])
    H0, H1 = T_inv @ d.G0, T_inv @ d.G1
    m = H1.shape[1]
    H = jnp.einsum("bij,bjk->bik", blocks, H1.reshape(nh, 2, m)) + H0.reshape(nh, 2, m)
    CT = d.C @ T
    E = CT @ H1 + d.D_u
    s0 = T_inv @ _static_state(model, u0) - H1 @ u0
    return _Modal(blocks, H, CT.reshape(-1, nh, 2), E, d.D_v, s0.reshape(nh, 2))


# --- block kernel: L steps at a time as matrix products ---------------------------------------
#
# With S_j the shifted modal state at step jL and u_{jL-1..jL+L} the block's road samples,
#
#     y_{jL+i} = Cm P^i S_j + sum_{l<i} Cm P^(i-1-l) H u_{jL+l} + E u_{jL+i}
#                + Dv (u_{jL+i+1} - u_{jL+i-1}) / (2 dt),
#     S_{j+1}  = P^L S_j + sum_{l<L} P^(L-1-l) H u_{jL+l}.
#
# The road is the same for every design, so the input-driven terms of all designs and all blocks
# of a chunk are one matrix product (designs x outputs x L rows, (L + 2) m columns, times the
# chunk's road samples). What is left per step is the free response O S_j (a batched product)
# and a scan over blocks with the block-diagonal P^L. P^i is formed by repeated 2 x 2 products
# (the damped modes keep |P^i| <= 1, so nothing grows; round-off grows like i eps).

BLOCK_STEPS = 16  # L: steps per block (the Toeplitz part costs 2 n_ch (L + 2) m flops a step)
CHUNK_BLOCKS = 32  # blocks per chunk of the outer scan (bounds the memory to ~ B L x chunk)


class _Blocks(NamedTuple):
    """Block coefficients of a batch of designs (leading axis B)."""

    PL: jax.Array  # (B, nh, 2, 2): P^L
    O: jax.Array  # (B, n_ch L, n): y rows of the free response, Cm P^i
    T: jax.Array  # (B, n_ch L, (L + 2) m): y rows on the block's road samples u_{jL-1..jL+L}
    Gam: jax.Array  # (B, n, L m): state after the block on u_{jL..jL+L-1}


def _block_coefficients(m: _Modal, dt, L: int) -> _Blocks:
    B, nh = m.P.shape[:2]
    n_ch, n_in = m.E.shape[1:]
    eye = jnp.broadcast_to(jnp.eye(2, dtype=m.P.dtype), m.P.shape)

    def power(Pi, _):
        return jnp.einsum("bhij,bhjk->bhik", m.P, Pi), Pi

    PL, Ps = jax.lax.scan(power, eye, None, length=L)  # Ps[i] = P^i, i < L; PL = P^L
    O = jnp.einsum("bchi,lbhij->bclhj", m.Cm, Ps)  # (B, n_ch, L, nh, 2)
    markov = jnp.einsum("bclhj,bhjk->bclk", O, m.H)  # Cm P^l H, (B, n_ch, L, m)
    gam = jnp.einsum("lbhij,bhjk->bhilk", Ps[::-1], m.H)  # P^(L-1-l) H, (B, nh, 2, L, m)
    # Toeplitz rows: column r holds u_{jL+q}, q = r - 1 in [-1, L].
    i = np.arange(L)[:, None]
    q = np.arange(L + 2)[None, :] - 1
    lag = i - 1 - q
    causal = ((lag >= 0) & (q >= 0)).astype(np.float64)
    T = jnp.take(markov, np.clip(lag, 0, L - 1), axis=2) * causal[None, None, :, :, None]
    dv = m.Dv / (2 * dt)
    T = (
        T
        + m.E[:, :, None, None, :] * (q == i)[None, None, :, :, None]
        + dv[:, :, None, None, :] * ((q == i + 1).astype(np.float64) - (q == i - 1))[..., None]
    )
    return _Blocks(
        PL,
        O.reshape(B, n_ch * L, 2 * nh),
        T.reshape(B, n_ch * L, (L + 2) * n_in),
        gam.reshape(B, 2 * nh, L * n_in),
    )


def _block_metrics(m: _Modal, U_ext, mask, dt, L: int = BLOCK_STEPS, G: int = CHUNK_BLOCKS):
    """Sum of squares and peak |y| (B, n_ch) of the modal recursion, L steps per product.

    ``U_ext``: road samples u_{-1..n} (the ends held as sampled), shape (n + 2, m) when one
    road serves every design or (B, n + 2, m); ``mask`` (n,) weights the statistics.
    """
    blocks = _block_coefficients(m, dt, L)
    B, nh = m.P.shape[:2]
    n_ch, n_in = m.E.shape[1:]
    n = mask.shape[0]
    shared = U_ext.ndim == 2
    n_chunks = -(-n // (L * G))
    n_pad = n_chunks * G * L
    # Pad the road by holding its last sample (finite, and masked out of the statistics).
    pad = [(0, n_pad - n)] + [(0, 0)]
    U_ext = jnp.pad(U_ext, pad if shared else [(0, 0), *pad], mode="edge")
    rows = np.arange(n_pad // L)[:, None] * L + np.arange(L + 2)[None, :]  # (n_blocks, L + 2)
    Ub = jnp.take(U_ext, rows, axis=-2)  # (..., n_blocks, L + 2, m)
    Ub = Ub.reshape(*Ub.shape[:-3], n_chunks, G, L + 2, n_in)
    Ub = jnp.moveaxis(Ub, -4, 0)  # (n_chunks, ..., G, L + 2, m)
    w = jnp.pad(mask, (0, n_pad - n)).reshape(n_chunks, G, L)
    w = jnp.swapaxes(w, 1, 2)  # (n_chunks, L, G)

    def chunk(carry, inp):
        S, ss, pk = carry  # S: (B, nh, 2)
        ub, wc = inp
        u_state = ub[..., 1 : L + 1, :].reshape(*ub.shape[:-2], L * n_in)
        u_out = ub.reshape(*ub.shape[:-2], (L + 2) * n_in)
        if shared:
            F = jnp.einsum("gk,bnk->gbn", u_state, blocks.Gam)
            Yf = jnp.einsum("bxr,gr->bxg", blocks.T, u_out)
        else:
            F = jnp.einsum("bgk,bnk->gbn", u_state, blocks.Gam)
            Yf = jnp.einsum("bxr,bgr->bxg", blocks.T, u_out)
        F = F.reshape(G, B, nh, 2)

        def step(S, f):
            return jnp.einsum("bhij,bhj->bhi", blocks.PL, S) + f, S

        S_next, Ss = jax.lax.scan(step, S, F)  # Ss[g]: state at the start of block g
        Y = Yf + jnp.einsum("bxn,gbn->bxg", blocks.O, Ss.reshape(G, B, 2 * nh))
        Y = Y.reshape(B, n_ch, L, G)
        ss = ss + jnp.sum(wc * Y * Y, axis=(2, 3))
        pk = jnp.maximum(pk, jnp.max(wc * jnp.abs(Y), axis=(2, 3)))
        return (S_next, ss, pk), None

    zeros = jnp.zeros((B, n_ch), dtype=m.E.dtype)
    (_, ss, pk), _ = jax.lax.scan(chunk, (m.s0, zeros, zeros), (Ub, w))
    return ss, pk


def _metrics_dense(flat, road, speed, dt, t_start, n, channels, unroll):
    return jax.vmap(lambda v: _dense_metrics_one(v, road, speed, dt, t_start, n, channels, unroll))(
        flat
    )


def _metrics_modal_fwd_impl(flat, road, speed, dt, t_start, n, channels, unroll, layout):
    shared, paired = layout
    t = jnp.arange(n) * dt
    mask = (t >= t_start - 1e-9 * dt).astype(t.dtype)
    if shared:  # one road for every design: sample it once, shape (n + 2, 4)
        U_ext = _road_samples_ext(road, flat.wheelbase[0], speed, dt, n)
        u0 = U_ext[1]
        modal = jax.vmap(lambda v: _modal_one(v, dt, channels, u0))(flat)
    else:  # the wheelbase differs: sample each design's road, shape (B, n + 2, 4)
        U_ext = jax.vmap(lambda wb: _road_samples_ext(road, wb, speed, dt, n))(flat.wheelbase)
        modal = jax.vmap(lambda v, u0: _modal_one(v, dt, channels, u0))(flat, U_ext[:, 1])
    if paired:  # left and right wheels see the same road: two inputs instead of four
        pair = lambda x: x[..., 0::2] + x[..., 1::2]  # noqa: E731  (corners 1+2 and 3+4)
        modal = modal._replace(H=pair(modal.H), E=pair(modal.E), Dv=pair(modal.Dv))
        U_ext = U_ext[..., 0::2]  # corners 1 and 3 (= 2 and 4)
    return _block_metrics(modal, U_ext, mask, dt)


@partial(jax.custom_vjp, nondiff_argnums=(5, 6, 7, 8))
def _metrics_modal(flat, road, speed, dt, t_start, n, channels, unroll, layout):
    return _metrics_modal_fwd_impl(flat, road, speed, dt, t_start, n, channels, unroll, layout)


def _metrics_modal_fwd(flat, road, speed, dt, t_start, n, channels, unroll, layout):
    out = _metrics_modal_fwd_impl(flat, road, speed, dt, t_start, n, channels, unroll, layout)
    return out, (flat, road, speed, dt, t_start)


def _metrics_modal_bwd(n, channels, unroll, layout, res, g):
    # The gradient is the dense stepper's (same numbers to round-off), so eigenvectors are never
    # differentiated (they are not differentiable where modes are degenerate).
    _, vjp = jax.vjp(lambda *a: _metrics_dense(*a, n, channels, unroll), *res)
    return vjp(g)


_metrics_modal.defvjp(_metrics_modal_fwd, _metrics_modal_bwd)


@partial(jax.jit, static_argnames=("n", "channels", "grid", "unroll", "method", "shared"))
def _metrics_jit(flat, road, key, speed, dt, t_start, *, n, channels, grid, unroll, method, shared):
    paired = road.paired  # static: from the road's kind and choices
    road = prepare_road(road, key, grid)
    if method == "dense":
        ss, pk = _metrics_dense(flat, road, speed, dt, t_start, n, channels, unroll)
    else:
        layout = (shared, paired)
        ss, pk = _metrics_modal(flat, road, speed, dt, t_start, n, channels, unroll, layout)
    t = jnp.arange(n) * dt
    count = jnp.sum(t >= t_start - 1e-9 * dt)
    return jnp.sqrt(ss / count), pk


def simulate_metrics(
    vehicle: Vehicle,
    road: Road,
    *,
    speed,
    duration: float,
    dt: float,
    key: jax.Array | None = None,
    channels: Sequence[str] = ("seat_acc", "head_acc"),
    t_start: float = 0.0,
    method: str = "modal",
    unroll: int = 8,
) -> Metrics:
    """R.m.s. and peak of chosen channels, accumulated inside the scan (no history stored).

    Memory is that of the designs' block coefficients (about 20 kB a design for two channels on
    identical tracks, 40 kB on four independent wheels) and one chunk of outputs, whatever the
    run's length, so 10 000 designs x 30 s fit.

    Arguments:
        vehicle: a :class:`Vehicle` or a batch (leading axes on every leaf).
        road, speed, duration, dt, key: as for :func:`simulate`.
        channels: names from :data:`ride_jax.CHANNELS`.
        t_start: statistics over ``t >= t_start``, s (skip the start transient).
        method: ``"modal"`` (fast, batch innermost) or ``"dense"``; equal to round-off, and
            both differentiable (the modal path's gradient is the dense path's).
        unroll: time steps per ``lax.scan`` iteration of the dense stepper and of the
            gradient (speed only; the modal path steps ``BLOCK_STEPS`` samples per product).

    Returns:
        :class:`Metrics`; ``rms[c]`` and ``peak[c]`` have the vehicle's batch shape.

    Raises:
        ValueError: as :func:`simulate`, and for ``t_start`` outside ``[0, duration]``.
    """
    road = crg_for_vehicle(road, vehicle)  # a CRG road's tyres: the vehicle's track
    if is_nonlinear(vehicle):  # see simulate(); ``method`` applies to the linear path only
        run = dict(speed=speed, duration=duration, dt=dt, key=key, channels=channels)
        rms, peak = simulate_metrics_nonlinear(vehicle, road, **run, t_start=t_start)
        return Metrics(rms=rms, peak=peak)
    dt, duration, n = _check_run(vehicle, road, speed, duration, dt, key, method)
    channels = _check_channels(channels, vehicle)
    t_start = float(t_start)
    if not (0.0 <= t_start <= (n - 1) * dt):
        raise ValueError(
            f"t_start must be in [0, {(n - 1) * dt!r}] s (the run's last sample), got {t_start!r}"
        )
    flat, shape = _flatten(vehicle)
    grid = road_grid(road, flat.wheelbase, speed, (n - 1) * dt, dt)
    key = jnp.zeros((2,), dtype=jnp.uint32) if key is None else key
    rms, peak = _metrics_jit(
        flat,
        road,
        key,
        speed,
        dt,
        t_start,
        n=n,
        channels=channels,
        grid=grid,
        unroll=int(unroll),
        method=method,
        shared=_uniform_wheelbase(flat),
    )
    rms, peak = _unflatten((rms, peak), shape)
    metrics = Metrics(
        rms={c: rms[..., i] for i, c in enumerate(channels)},
        peak={c: peak[..., i] for i, c in enumerate(channels)},
    )
    return refuse_invalid(vehicle, metrics, "simulate_metrics")
