"""Equations of motion of the 10-DOF model: mass, damping, stiffness and road-input matrices.

Degrees of freedom, in this order (index: name, unit):

    0 z_head, 1 z_body, 2 z_seat (m): driver head, driver body, seat mass;
    3 bounce z_s (m), 4 pitch theta (rad, nose down), 5 roll phi (rad, right side up);
    6..9 z_wheel_1..4 (m): unsprung masses, corners 1 front left, 2 front right, 3 rear right,
    4 rear left.

Road input ``u`` is the vertical road displacement under the four tyres (m, same corner order).

Every spring and damper is an element between two points whose displacements are linear in ``q``
and ``u``: elongation ``e = r . q - s . u``. Summing ``k r r^T`` gives K (symmetric by construction,
which the paper's printed eqs. 5-6 are not: see ``shared/paper/NOTES.md``), ``k r s^T`` gives the
road stiffness matrix. The equations of motion are

    M q'' + C q' + K q = K_road u + C_road u'.

The anti-roll bars are torsion elements on the axle roll angle
``(deflection_right - deflection_left) / track`` with stiffness in N m/rad.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._vehicle import Vehicle

__all__ = [
    "DOF_NAMES",
    "CHANNELS",
    "GRAVITY",
    "Matrices",
    "StateSpace",
    "matrices",
    "state_space",
    "static_equilibrium",
]

DOF_NAMES: tuple[str, ...] = (
    "z_head",
    "z_body",
    "z_seat",
    "bounce",
    "pitch",
    "roll",
    "z_wheel_1",
    "z_wheel_2",
    "z_wheel_3",
    "z_wheel_4",
)
N_DOF = 10
N_ROAD = 4
GRAVITY = 9.80665  # m/s^2, standard gravity

# Output channels of the state-space model (unit in brackets), in this order. The first six are
# the paper's figures; per-corner channels follow the corner numbering.
CHANNELS: tuple[str, ...] = (
    "head_acc",
    "body_acc",
    "seat_acc",  # absolute vertical accelerations [m/s^2]
    "bounce",
    "pitch",
    "roll",  # sprung-mass motion [m, rad, rad]
    "z_head",
    "z_body",
    "z_seat",  # displacements [m]
    "z_wheel_1",
    "z_wheel_2",
    "z_wheel_3",
    "z_wheel_4",  # unsprung displacements [m]
    "bounce_acc",
    "pitch_acc",
    "roll_acc",  # [m/s^2, rad/s^2, rad/s^2]
    "wheel_acc_1",
    "wheel_acc_2",
    "wheel_acc_3",
    "wheel_acc_4",  # [m/s^2]
    "susp_defl_1",
    "susp_defl_2",
    "susp_defl_3",
    "susp_defl_4",  # body corner - wheel [m]
    "tyre_force_1",
    "tyre_force_2",
    "tyre_force_3",
    "tyre_force_4",  # dynamic, compression + [N]
)
CHANNEL_UNITS: dict[str, str] = {
    **{c: "m/s^2" for c in CHANNELS if c.endswith("_acc") or c.startswith("wheel_acc")},
    "pitch_acc": "rad/s^2",
    "roll_acc": "rad/s^2",
    "bounce": "m",
    "pitch": "rad",
    "roll": "rad",
    **{c: "m" for c in CHANNELS if c.startswith(("z_", "susp_defl"))},
    **{c: "N" for c in CHANNELS if c.startswith("tyre_force")},
}


class Matrices(NamedTuple):
    """Second-order model ``M q'' + C q' + K q = K_road u + C_road u'``.

    Shapes (before any batch axes): ``M``, ``C``, ``K`` (10, 10) in kg / N s/m / N/m (and the
    rotational equivalents for pitch and roll rows); ``K_road``, ``C_road`` (10, 4).
    """

    M: jax.Array
    C: jax.Array
    K: jax.Array
    K_road: jax.Array
    C_road: jax.Array


class StateSpace(NamedTuple):
    """First-order model with state ``x = [q, q']`` (20) and input ``w = [u, u']`` (8).

    ``x' = A x + B w``; outputs ``y = C x + D w`` are the :data:`CHANNELS`. ``D`` acts on road
    velocity only through tyre damping (zero for the paper's vehicle).
    """

    A: jax.Array  # (20, 20)
    B: jax.Array  # (20, 8)
    C: jax.Array  # (n_channels, 20)
    D: jax.Array  # (n_channels, 8)


def _corner_geometry(v: Vehicle) -> tuple[jax.Array, jax.Array]:
    """Paper-frame coordinates (x rearward, y right) of the four suspension attachment points."""
    l_f = jnp.asarray(v.l_front)
    l_r = jnp.asarray(v.l_rear)
    x = jnp.stack([-l_f, -l_f, l_r, l_r], axis=-1)
    sign = jnp.array([-1.0, 1.0, 1.0, -1.0])
    y = sign * v.half_track
    return x, y


def _elements(v: Vehicle) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Element table: ``R`` (n, 10), ``S`` (n, 4), stiffness (n,), damping (n,)."""
    eye = jnp.eye(N_DOF)
    x, y = _corner_geometry(v)
    wheel = eye[6:10]
    # Body point above each corner: z_s + x theta + y phi.
    corner = eye[3][None, :] + x[:, None] * eye[4][None, :] + y[:, None] * eye[5][None, :]
    seat_point = eye[3] - v.x_seat * eye[4] + v.y_seat * eye[5]
    susp = corner - wheel  # suspension deflection (extension positive)
    zeros4 = jnp.zeros((N_ROAD,))

    rows = [
        eye[0] - eye[1],  # head: head - body
        eye[1] - eye[2],  # body: body - seat
        eye[2] - seat_point,  # seat: seat - attachment on the sprung mass
        *susp,  # four suspension elements
        *wheel,  # four tyres: wheel - road
        (susp[1] - susp[0]) / (y[1] - y[0]),  # front anti-roll bar (axle roll angle)
        (susp[2] - susp[3]) / (y[2] - y[3]),  # rear anti-roll bar
    ]
    road = [zeros4, zeros4, zeros4, *([zeros4] * 4), *jnp.eye(N_ROAD), zeros4, zeros4]
    k = jnp.stack(
        [
            v.k_head,
            v.k_body,
            v.k_seat,
            *jnp.moveaxis(v.k_susp, -1, 0),
            *jnp.moveaxis(v.k_tyre, -1, 0),
            v.k_arb_front,
            v.k_arb_rear,
        ]
    )
    c = jnp.stack(
        [
            v.c_head,
            v.c_body,
            v.c_seat,
            *jnp.moveaxis(v.c_susp, -1, 0),
            *jnp.moveaxis(v.c_tyre, -1, 0),
            jnp.zeros_like(v.k_arb_front),
            jnp.zeros_like(v.k_arb_rear),
        ]
    )
    return jnp.stack(rows), jnp.stack(road), k, c


def matrices(vehicle: Vehicle) -> Matrices:
    """Assemble M, C, K and the road-input matrices of one vehicle.

    Arguments:
        vehicle: a single :class:`Vehicle` (use ``jax.vmap`` for a batch).

    Returns:
        :class:`Matrices`, each in SI units, DOF order :data:`DOF_NAMES`.
    """
    v = vehicle
    if v.batch_shape:
        raise ValueError(
            f"matrices() takes a single vehicle, got batch shape {v.batch_shape}; use jax.vmap"
        )
    R, S, k, c = _elements(v)
    K = R.T @ (k[:, None] * R)
    C = R.T @ (c[:, None] * R)
    K_road = R.T @ (k[:, None] * S)
    C_road = R.T @ (c[:, None] * S)
    m = jnp.stack(
        [
            v.m_head,
            v.m_body,
            v.m_seat,
            v.m_sprung,
            v.I_pitch,
            v.I_roll,
            *jnp.moveaxis(v.m_unsprung, -1, 0),
        ]
    )
    return Matrices(jnp.diag(m), C, K, K_road, C_road)


def _output_rows(v: Vehicle, mats: Matrices) -> tuple[jax.Array, jax.Array]:
    """``C`` (n_channels, 20) and ``D`` (n_channels, 8) for :data:`CHANNELS`."""
    M, C, K, K_road, C_road = mats
    m_inv = 1.0 / jnp.diag(M)
    # q'' = M^-1 (-K q - C q' + K_road u + C_road u').
    acc_x = jnp.concatenate([-m_inv[:, None] * K, -m_inv[:, None] * C], axis=1)
    acc_w = jnp.concatenate([m_inv[:, None] * K_road, m_inv[:, None] * C_road], axis=1)
    eye = jnp.eye(2 * N_DOF)
    zeros_w = jnp.zeros((1, 2 * N_ROAD))
    R, _, _, _ = _elements(v)
    susp = R[3:7]  # suspension deflection rows in q
    disp = lambda i: eye[i][None, :]  # noqa: E731
    # Dynamic tyre force (compression positive) = k_t (u - z_w) + c_t (u' - z_w').
    kt, ct = v.k_tyre, v.c_tyre
    tyre_x = jnp.concatenate(
        [-kt[:, None] * jnp.eye(N_DOF)[6:10], -ct[:, None] * jnp.eye(N_DOF)[6:10]], axis=1
    )
    tyre_w = jnp.concatenate([jnp.diag(kt), jnp.diag(ct)], axis=1)
    susp_x = jnp.concatenate([susp, jnp.zeros_like(susp)], axis=1)
    C_out = jnp.concatenate(
        [
            acc_x[0:3],
            disp(3),
            disp(4),
            disp(5),
            disp(0),
            disp(1),
            disp(2),
            eye[6:10],
            acc_x[3:6],
            acc_x[6:10],
            susp_x,
            tyre_x,
        ]
    )
    D_out = jnp.concatenate(
        [
            acc_w[0:3],
            zeros_w,
            zeros_w,
            zeros_w,
            *([zeros_w] * 3),
            jnp.zeros((4, 2 * N_ROAD)),
            acc_w[3:6],
            acc_w[6:10],
            jnp.zeros((4, 2 * N_ROAD)),
            tyre_w,
        ]
    )
    return C_out, D_out


def state_matrix(mats: Matrices) -> jax.Array:
    """The (20, 20) state matrix ``A`` of ``x = [q, q']`` from assembled matrices."""
    M, C, K, _, _ = mats
    m_inv = (1.0 / jnp.diag(M))[:, None]
    zeros = jnp.zeros((N_DOF, N_DOF))
    return jnp.block([[zeros, jnp.eye(N_DOF)], [-m_inv * K, -m_inv * C]])


def state_space(vehicle: Vehicle) -> StateSpace:
    """State-space form of one vehicle: state ``[q, q']``, input ``[u, u']``, outputs CHANNELS."""
    mats = matrices(vehicle)
    M, _, _, K_road, C_road = mats
    m_inv = (1.0 / jnp.diag(M))[:, None]
    A = state_matrix(mats)
    B = jnp.block([[jnp.zeros((N_DOF, 2 * N_ROAD))], [m_inv * K_road, m_inv * C_road]])
    C_out, D_out = _output_rows(vehicle, mats)
    return StateSpace(A, B, C_out, D_out)


class StaticEquilibrium(NamedTuple):
    """Static deflection under gravity.

    ``q`` (10,): DOF displacements from the unloaded springs (m, rad), negative = down.
    ``tyre_load`` (4,): static tyre load per corner, N (compression positive).
    ``susp_load`` (4,): static suspension spring force per corner, N (compression positive).
    """

    q: jax.Array
    tyre_load: jax.Array
    susp_load: jax.Array


def static_equilibrium(vehicle: Vehicle) -> StaticEquilibrium:
    """Deflections and loads of one vehicle standing on a flat road under gravity (GRAVITY)."""
    mats = matrices(vehicle)
    weight = jnp.diag(mats.M) * jnp.array([1, 1, 1, 1, 0, 0, 1, 1, 1, 1.0]) * GRAVITY
    q = jnp.linalg.solve(mats.K, -weight)
    R, _, _, _ = _elements(vehicle)
    tyre_load = -vehicle.k_tyre * q[6:10]
    susp_load = -vehicle.k_susp * (R[3:7] @ q)
    return StaticEquilibrium(q, tyre_load, susp_load)
