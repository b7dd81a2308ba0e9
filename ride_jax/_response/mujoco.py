"""Cross-validation: the 10-DOF vehicle rebuilt as a MuJoCo multibody model (as the paper's ADAMS).

The MuJoCo model is an independent implementation of the same vehicle: it is generated from the
:class:`~ride_jax.Vehicle` parameters and geometry only (never from :func:`ride_jax.matrices`), with
rigid bodies, joints and spring-damper tendons, and MuJoCo does its own kinematics, mass matrix and
integration. Agreement with ride_jax is evidence that the element assembly (and the paper's errata
as resolved in docs/model.md) is right, not just self-consistent.

Model (MuJoCo world frame: x forward, y left, z up; sites stacked 0.3 m apart, so every
tendon is vertical and 0.3 m long at rest):

- ``sprung``: the body, at the CG, with three joints in series at the CG: slide ``bounce`` (z),
  hinge ``pitch`` about the lateral axis (+y, so positive is nose down, as in ride_jax) and hinge
  ``roll`` about the longitudinal axis (-x, so positive lifts the right side: ride_jax's body-point
  displacement ``z_s + x theta + y phi`` with ``y`` to the right). Mass ``m_sprung``, principal
  inertias ``I_roll``, ``I_pitch`` (yaw inertia ``max`` of the two: yaw is not a DOF).
- ``wheel_1..4``: unsprung masses on vertical slide joints under the corners (1 front left,
  2 front right, 3 rear right, 4 rear left), a suspension tendon (``k_susp``, ``c_susp``) to the
  body's corner site and a tyre tendon (``k_tyre``, ``c_tyre``) to a mocap ``road_i`` body that
  follows the road profile.
- ``seat``, ``driver_body``, ``head``: masses on vertical slide joints above the seat point
  (``x_seat`` forward of the CG, ``y_seat`` to the right), chained by tendons: body seat site ->
  seat (``k_seat``, ``c_seat``) -> driver body (``k_body``, ``c_body``) -> head (``k_head``,
  ``c_head``).
- anti-roll bars (when non-zero): fixed tendons on the axle roll angle
  ``roll + (z_wheel_left - z_wheel_right) / track``, stiffness in N m/rad.

Gravity is off. ride_jax's model is about static equilibrium (every displacement is measured from
it), so with gravity on the springs would need preloads chosen to hold the weight, and the preload
of a tilting tendon adds a small geometric stiffness (load / length) that ride_jax's linear model
does not have. With gravity off and every rest length equal to the modelled length the MuJoCo
model's equilibrium is its reference pose, and what is compared is the dynamics about it.

Mocap bodies have no velocity, so a tyre tendon's damping sees only the wheel's velocity; the road
velocity part ``c_tyre u'`` is applied as a generalised force on the wheel joint. The road is held
at its value at mid-step during each step (second-order accurate in the time step).

MuJoCo is an optional dependency (``pip install 'ride-jax[mujoco]'``), imported inside the
functions, so ``import ride_jax`` works without it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .._model.assembly import DOF_NAMES
from .._model.modes import MODE_LABELS
from .._road.roads import SineRoad, is_road
from .._vehicle.vehicle import Vehicle

__all__ = [
    "MujocoModes",
    "MujocoResponse",
    "mujoco_xml",
    "mujoco_model",
    "mujoco_modes",
    "mujoco_simulate",
]

INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
# Channels returned by mujoco_simulate, in ride_jax's names and sign conventions.
MUJOCO_CHANNELS: tuple[str, ...] = (
    "head_acc",
    "body_acc",
    "seat_acc",
    "bounce",
    "pitch",
    "roll",
    "z_head",
    "z_body",
    "z_seat",
    "z_wheel_1",
    "z_wheel_2",
    "z_wheel_3",
    "z_wheel_4",
)
_LEVEL = 0.3  # m, vertical distance between stacked sites: every tendon's rest length
_CG_HEIGHT = 2 * _LEVEL  # m, CG above the road sites (visual only: tendons are vertical)


def _import_mujoco():
    try:
        import mujoco
    except ImportError as err:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            "the MuJoCo cross-check needs the mujoco package: pip install 'ride-jax[mujoco]'"
        ) from err
    return mujoco


def _single(vehicle: Vehicle) -> dict[str, Any]:
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle must be a ride_jax.Vehicle, got {type(vehicle).__name__}")
    if vehicle.batch_shape:
        raise ValueError(
            f"the MuJoCo model takes a single vehicle, got batch shape {vehicle.batch_shape}"
        )
    return vehicle.to_dict()


def _check_step(timestep: float, integrator: str) -> None:
    if not (isinstance(timestep, int | float) and math.isfinite(timestep) and 0 < timestep <= 0.1):
        raise ValueError(f"timestep must be in (0, 0.1] s, got {timestep!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")


def _f(x: float) -> str:
    return repr(float(x))


def _corners(p: dict[str, Any]) -> list[tuple[float, float]]:
    """MuJoCo (x forward, y left) coordinates of the four corners, relative to the CG."""
    b = p["half_track"]
    return [
        (p["l_front"], b[0]),  # 1 front left
        (p["l_front"], -b[1]),  # 2 front right
        (-p["l_rear"], -b[2]),  # 3 rear right
        (-p["l_rear"], b[3]),  # 4 rear left
    ]


def mujoco_xml(vehicle: Vehicle, *, timestep: float = 1e-3, integrator: str = "RK4") -> str:
    """The MJCF (MuJoCo XML) text of a vehicle's multibody model.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle`.
        timestep: MuJoCo time step, s, in (0, 0.1].
        integrator: one of ``"RK4"``, ``"implicitfast"``, ``"implicit"``, ``"Euler"``.

    Returns:
        The MJCF document as a string (``mujoco.MjModel.from_xml_string`` loads it).

    Raises:
        ValueError: for a batch of vehicles, a bad time step or an unknown integrator.
    """
    p = _single(vehicle)
    _check_step(timestep, integrator)
    corners = _corners(p)
    seat_xy = (p["x_seat"], -p["y_seat"])  # forward, and right = -y in MuJoCo
    z_cg = _CG_HEIGHT
    i_yaw = max(p["I_roll"], p["I_pitch"])
    vis = 'contype="0" conaffinity="0"'

    lines = [
        '<mujoco model="ride_jax_vehicle">',
        '  <compiler angle="radian" inertiafromgeom="false"/>',
        f'  <option timestep="{_f(timestep)}" integrator="{integrator}" gravity="0 0 0">',
        '    <flag contact="disable"/>',
        "  </option>",
        "  <worldbody>",
        f'    <body name="sprung" pos="0 0 {_f(z_cg)}">',
        f'      <inertial pos="0 0 0" mass="{_f(p["m_sprung"])}" '
        f'diaginertia="{_f(p["I_roll"])} {_f(p["I_pitch"])} {_f(i_yaw)}"/>',
        '      <joint name="bounce" type="slide" axis="0 0 1" pos="0 0 0"/>',
        '      <joint name="pitch" type="hinge" axis="0 1 0" pos="0 0 0"/>',
        '      <joint name="roll" type="hinge" axis="-1 0 0" pos="0 0 0"/>',
        f'      <geom type="box" size="{_f(max(p["l_front"], p["l_rear"]))} '
        f'{_f(max(p["half_track"]))} 0.05" rgba="0.6 0.6 0.8 0.5" {vis}/>',
    ]
    for i, (x, y) in enumerate(corners, start=1):
        lines.append(f'      <site name="corner_{i}" pos="{_f(x)} {_f(y)} 0"/>')
    lines.append(f'      <site name="seat_mount" pos="{_f(seat_xy[0])} {_f(seat_xy[1])} 0"/>')
    lines.append("    </body>")

    # Seat, driver body and head: each a world body on its own vertical slide (absolute motion).
    for k, (name, mass) in enumerate(
        (("seat", p["m_seat"]), ("driver_body", p["m_body"]), ("head", p["m_head"])), start=1
    ):
        joint = {"seat": "z_seat", "driver_body": "z_body", "head": "z_head"}[name]
        lines += [
            f'    <body name="{name}" pos="{_f(seat_xy[0])} {_f(seat_xy[1])} '
            f'{_f(z_cg + k * _LEVEL)}">',
            f'      <inertial pos="0 0 0" mass="{_f(mass)}" diaginertia="0.01 0.01 0.01"/>',
            f'      <joint name="{joint}" type="slide" axis="0 0 1"/>',
            f'      <geom type="sphere" size="0.05" rgba="0.8 0.5 0.3 1" {vis}/>',
            f'      <site name="{name}" pos="0 0 0"/>',
            "    </body>",
        ]
    for i, (x, y) in enumerate(corners, start=1):
        lines += [
            f'    <body name="wheel_{i}" pos="{_f(x)} {_f(y)} {_f(_LEVEL)}">',
            f'      <inertial pos="0 0 0" mass="{_f(p["m_unsprung"][i - 1])}" '
            'diaginertia="0.01 0.01 0.01"/>',
            f'      <joint name="z_wheel_{i}" type="slide" axis="0 0 1"/>',
            f'      <geom type="cylinder" size="0.1 0.05" euler="1.5708 0 0" {vis}/>',
            f'      <site name="wheel_{i}" pos="0 0 0"/>',
            "    </body>",
            f'    <body name="road_{i}" mocap="true" pos="{_f(x)} {_f(y)} 0">',
            f'      <site name="road_{i}" pos="0 0 0"/>',
            "    </body>",
        ]
    lines.append("  </worldbody>")

    def spring(name: str, a: str, b: str, k: float, c: float) -> list[str]:
        return [
            f'    <spatial name="{name}" stiffness="{_f(k)}" damping="{_f(c)}" '
            f'springlength="{_f(_LEVEL)}">',
            f'      <site site="{a}"/>',
            f'      <site site="{b}"/>',
            "    </spatial>",
        ]

    lines.append("  <tendon>")
    lines += spring("seat", "seat_mount", "seat", p["k_seat"], p["c_seat"])
    lines += spring("driver_body", "seat", "driver_body", p["k_body"], p["c_body"])
    lines += spring("head", "driver_body", "head", p["k_head"], p["c_head"])
    for i in range(1, 5):
        lines += spring(f"susp_{i}", f"corner_{i}", f"wheel_{i}", p["k_susp"][i - 1],
                        p["c_susp"][i - 1])  # fmt: skip
        lines += spring(f"tyre_{i}", f"wheel_{i}", f"road_{i}", p["k_tyre"][i - 1],
                        p["c_tyre"][i - 1])  # fmt: skip
    # Anti-roll bars: torsion on the axle roll angle, roll + (z_left - z_right) / track.
    b = p["half_track"]
    for name, k_arb, left, right, track in (
        ("arb_front", p["k_arb_front"], 1, 2, b[0] + b[1]),
        ("arb_rear", p["k_arb_rear"], 4, 3, b[2] + b[3]),
    ):
        if k_arb > 0:
            lines += [
                f'    <fixed name="{name}" stiffness="{_f(k_arb)}" springlength="0">',
                '      <joint joint="roll" coef="1"/>',
                f'      <joint joint="z_wheel_{left}" coef="{_f(1 / track)}"/>',
                f'      <joint joint="z_wheel_{right}" coef="{_f(-1 / track)}"/>',
                "    </fixed>",
            ]
    lines += ["  </tendon>", "</mujoco>", ""]
    return "\n".join(lines)


def mujoco_model(vehicle: Vehicle, *, timestep: float = 1e-3, integrator: str = "RK4"):
    """Compile a vehicle's MuJoCo model (see :func:`mujoco_xml` for the arguments).

    Returns:
        ``mujoco.MjModel``; its joints are named after :data:`ride_jax.DOF_NAMES`.
    """
    mujoco = _import_mujoco()
    return mujoco.MjModel.from_xml_string(
        mujoco_xml(vehicle, timestep=timestep, integrator=integrator)
    )


def _dof_index(model) -> np.ndarray:
    """MuJoCo DOF address of each ride_jax DOF (order :data:`DOF_NAMES`)."""
    return np.array([int(model.joint(name).dofadr[0]) for name in DOF_NAMES])


@dataclasses.dataclass(frozen=True)
class MujocoModes:
    """Modes of the MuJoCo model, sorted by undamped frequency, in ride_jax's DOF order.

    Attributes:
        frequency_hz: undamped natural frequencies, Hz, (10,), from the finite-difference
            stiffness of MuJoCo's passive forces and its mass matrix (``mj_fullM``).
        damped_frequency_hz: damped frequencies from ``mjd_transitionFD``, Hz, (10,).
        damping_ratio: damping ratios from ``mjd_transitionFD``, (10,).
        shapes: undamped mode shapes, one per column, (10, 10), DOF order of ``DOF_NAMES``.
        labels: the dominant DOF of each mode by kinetic energy, named as ``ride_jax.MODE_LABELS``.
        stiffness, mass: the linearised K and M, (10, 10), SI units, DOF order ``DOF_NAMES``.
    """

    frequency_hz: np.ndarray
    damped_frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    labels: list[str]
    stiffness: np.ndarray
    mass: np.ndarray


def _greedy(score: np.ndarray) -> np.ndarray:
    """Row chosen for each column, distinct rows, best score first."""
    s = score.astype(float).copy()
    out = np.full(s.shape[1], -1)
    for _ in range(s.shape[1]):
        r, c = np.unravel_index(np.argmax(s), s.shape)
        out[c] = r
        s[r, :] = -np.inf
        s[:, c] = -np.inf
    return out


def mujoco_modes(
    vehicle: Vehicle,
    *,
    damped: str = "derivative",
    timestep: float = 1e-3,
    integrator: str = "implicitfast",
    eps: float = 1e-6,
) -> MujocoModes:
    """Linearise the MuJoCo model at its equilibrium and return its modes.

    Undamped frequencies: ``K v = w^2 M v`` with ``K = -d qfrc_passive / d qpos`` (central
    differences of step ``eps``) and ``M`` from ``mj_fullM``. Damped frequencies and damping
    ratios come from the eigenvalues of MuJoCo's linearised first-order dynamics, matched to the
    undamped modes by shape:

    - ``damped="derivative"``: continuous time, ``A = d(qvel, qacc) / d(qpos, qvel)`` by central
      differences of ``mj_forward`` (no integrator involved);
    - ``damped="transition"``: the discrete one-step transition ``mjd_transitionFD`` of the chosen
      integrator and time step, mapped to continuous time by ``log(z) / timestep``; it differs from
      the derivative by the integrator's error, O(timestep) for the implicit ones.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle`.
        damped: ``"derivative"`` or ``"transition"``.
        timestep: s, the step of the transition (``damped="transition"`` only).
        integrator: ``"implicitfast"``, ``"implicit"`` or ``"Euler"`` (MuJoCo has no transition
            derivative for RK4).
        eps: finite-difference step, m or rad, in (0, 0.01).

    Returns:
        :class:`MujocoModes`.

    Raises:
        ValueError: for bad arguments (see :func:`mujoco_xml`), ``eps`` out of range, or RK4 with
            ``damped="transition"``.
    """
    if not (isinstance(eps, int | float) and 0 < eps < 1e-2):
        raise ValueError(f"eps must be in (0, 0.01) m or rad, got {eps!r}")
    if damped not in ("derivative", "transition"):
        raise ValueError(f"damped must be 'derivative' or 'transition', got {damped!r}")
    if damped == "transition" and integrator == "RK4":
        raise ValueError("integrator='RK4' has no transition derivative in MuJoCo; use "
                         "'implicitfast', 'implicit' or 'Euler'")  # fmt: skip
    mujoco = _import_mujoco()
    model = mujoco_model(vehicle, timestep=timestep, integrator=integrator)
    data = mujoco.MjData(model)
    idx = _dof_index(model)
    n = model.nv
    q0 = model.qpos0.copy()

    def forward(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data.qpos[:] = qpos
        data.qvel[:] = qvel
        mujoco.mj_forward(model, data)
        return data.qfrc_passive.copy(), data.qacc.copy()

    K = np.empty((n, n))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    zero = np.zeros(n)
    for j in range(n):
        d = np.zeros(n)
        d[j] = eps
        (f_plus, a_plus), (f_minus, a_minus) = forward(q0 + d, zero), forward(q0 - d, zero)
        K[:, j] = -(f_plus - f_minus) / (2 * eps)
        A[n:, j] = (a_plus - a_minus) / (2 * eps)
        A[n:, n + j] = (forward(q0, d)[1] - forward(q0, -d)[1]) / (2 * eps)
    forward(q0, zero)
    M = np.zeros((n, n))
    mujoco.mj_fullM(model, data, M)
    K = K[np.ix_(idx, idx)]
    M = M[np.ix_(idx, idx)]
    K_sym = 0.5 * (K + K.T)

    # Symmetric form with the Cholesky factor of M (M is diagonal here, but need not be).
    Li = np.linalg.inv(np.linalg.cholesky(M))
    w2, u = np.linalg.eigh(Li @ K_sym @ Li.T)
    shapes = Li.T @ u  # mass-normalised
    freq = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    energy = shapes * (M @ shapes)  # kinetic-energy share of each DOF; columns sum to 1
    labels = [MODE_LABELS[int(r)] for r in _greedy(energy)]

    if damped == "transition":
        A = np.zeros((2 * n + model.na, 2 * n + model.na))
        mujoco.mjd_transitionFD(model, data, eps, True, A, None, None, None)
        z, vec = np.linalg.eig(A)
        lam = np.log(z.astype(complex)) / timestep
    else:
        lam, vec = np.linalg.eig(A)
    psi = vec[:n][idx]  # position part, ride_jax DOF order
    num = np.abs(shapes.T @ (M @ psi)) ** 2
    den = np.real(np.sum(np.conj(psi) * (M @ psi), axis=0))
    score = np.where(np.imag(lam)[None, :] >= 0, num / den, -1.0).T
    lam1 = lam[_greedy(score)]
    return MujocoModes(
        frequency_hz=freq,
        damped_frequency_hz=np.abs(np.imag(lam1)) / (2 * np.pi),
        damping_ratio=-np.real(lam1) / np.abs(lam1),
        shapes=shapes,
        labels=labels,
        stiffness=K_sym,
        mass=M,
    )


@dataclasses.dataclass(frozen=True)
class MujocoResponse:
    """Time histories from :func:`mujoco_simulate`.

    Attributes:
        t: sample times, s, (n,).
        channels: name -> (n,) array, names and units as :data:`ride_jax.CHANNELS`
            (accelerations m/s^2 absolute, displacements m, pitch and roll rad, ride_jax signs).
        road: road displacement under the four wheels at the sample times, m, (n, 4).
    """

    t: np.ndarray
    channels: dict[str, np.ndarray]
    road: np.ndarray


def mujoco_simulate(
    vehicle: Vehicle,
    road: SineRoad | Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None,
    *,
    speed_kmh: float = 80.0,
    duration: float = 30.0,
    timestep: float = 1e-3,
    integrator: str = "RK4",
    sample_every: int = 1,
) -> MujocoResponse:
    """Drive the MuJoCo model over a road from rest at equilibrium and record its response.

    Arguments:
        vehicle: a single :class:`~ride_jax.Vehicle`.
        road: a :class:`~ride_jax.SineRoad` (default: the paper's 1 mm, 0.8 Hz sine; the rear
            wheels see it delayed by wheelbase / speed and nothing before), or a callable
            ``road(t) -> (u, u_dot)`` giving the road displacement (m) and velocity (m/s) under
            the four wheels at time ``t`` (s), each shape (4,).
        speed_kmh: km/h (> 0); sets the rear-wheel delay of a :class:`SineRoad`.
        duration: simulated time, s (> 0).
        timestep: MuJoCo time step, s, in (0, 0.1].
        integrator: ``"RK4"`` (default), ``"implicitfast"``, ``"implicit"`` or ``"Euler"``.
        sample_every: record every n-th step (>= 1).

    Returns:
        :class:`MujocoResponse` sampled at ``t = 0, sample_every * timestep, ...``.

    Raises:
        ValueError: for a bad argument, naming it and the valid range.
    """
    p = _single(vehicle)
    _check_step(timestep, integrator)
    for name, value in (("speed_kmh", speed_kmh), ("duration", duration)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0 and finite, got {value!r}")
    if not (isinstance(sample_every, int) and sample_every >= 1):
        raise ValueError(f"sample_every must be an integer >= 1, got {sample_every!r}")
    if road is None:
        road = SineRoad()
    if is_road(road):  # a Road's heights and rates (a SineRoad's in closed form)
        profile = road.wheel_motion(p["l_front"] + p["l_rear"], speed_kmh / 3.6)
    elif callable(road):
        profile = road
    else:
        raise ValueError(f"road must be a ride_jax.Road or a callable road(t), got {road!r}")

    mujoco = _import_mujoco()
    model = mujoco_model(vehicle, timestep=timestep, integrator=integrator)
    data = mujoco.MjData(model)
    idx = _dof_index(model)
    wheel_dof = idx[6:10]
    mocap = np.array([int(model.body(f"road_{i}").mocapid[0]) for i in range(1, 5)])
    c_tyre = np.asarray(p["c_tyre"])
    n_steps = int(round(duration / timestep))
    n_out = n_steps // sample_every + 1
    q_out = np.empty((n_out, 10))
    a_out = np.empty((n_out, 10))
    u_out = np.empty((n_out, 4))

    def apply_road(t: float) -> np.ndarray:
        u, u_dot = (np.asarray(x, dtype=float) for x in profile(t))
        data.mocap_pos[mocap, 2] = u
        data.qfrc_applied[wheel_dof] = c_tyre * u_dot  # the road-velocity half of tyre damping
        return u

    k = 0
    for step in range(n_steps + 1):
        t = step * timestep
        if step % sample_every == 0:
            u_out[k] = apply_road(t)
            mujoco.mj_forward(model, data)
            q_out[k] = data.qpos[idx]
            a_out[k] = data.qacc[idx]
            k += 1
        if step == n_steps:
            break
        apply_road(t + 0.5 * timestep)  # mid-step road: second order in the time step
        mujoco.mj_step(model, data)
    t_out = np.arange(n_out) * sample_every * timestep
    channels = {
        "head_acc": a_out[:, 0],
        "body_acc": a_out[:, 1],
        "seat_acc": a_out[:, 2],
        "bounce": q_out[:, 3],
        "pitch": q_out[:, 4],
        "roll": q_out[:, 5],
        "z_head": q_out[:, 0],
        "z_body": q_out[:, 1],
        "z_seat": q_out[:, 2],
        **{f"z_wheel_{i}": q_out[:, 5 + i] for i in range(1, 5)},
    }
    return MujocoResponse(t=t_out, channels=channels, road=u_out)
