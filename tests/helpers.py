"""Shared, independent references for the tests: the model from its equations, in numpy/scipy.

Nothing here calls ride_jax's assembly: the equations of motion are written again from the
element definitions of docs/model.md (each elongation spelled out in the DOFs), the outputs from
their definitions, the time response by ``scipy.signal.lsim`` and the frequency response by a
dense complex solve per frequency. Only ``Vehicle`` fields are read (as numpy floats).
"""

from __future__ import annotations

import numpy as np
import scipy.signal

G = 9.80665
CHANNELS = (
    "head_acc",
    "body_acc",
    "seat_acc",
    "bounce",
    "pitch",
    "roll",
    "z_head",
    "z_body",
    "z_seat",
    *(f"z_wheel_{i}" for i in range(1, 5)),
    "bounce_acc",
    "pitch_acc",
    "roll_acc",
    *(f"wheel_acc_{i}" for i in range(1, 5)),
    *(f"susp_defl_{i}" for i in range(1, 5)),
    *(f"tyre_force_{i}" for i in range(1, 5)),
    "floor_acc",
    "seat_acc_x",
    "seat_acc_y",
)


def _f(vehicle, name):
    return np.asarray(getattr(vehicle, name), dtype=float)


def corner_xy(vehicle):
    """Paper-frame (x rearward, y right) corner coordinates, corners FL, FR, RR, RL."""
    lf, lr, b = _f(vehicle, "l_front"), _f(vehicle, "l_rear"), _f(vehicle, "half_track")
    return np.array([-lf, -lf, lr, lr]), np.array([-b[0], b[1], b[2], -b[3]])


def _elongations(vehicle, q, u):
    """Every element's elongation (extension positive) and its (stiffness, damping)."""
    zh, zc, zb, zs, th, ph = q[:6]
    zw = q[6:10]
    x, y = corner_xy(vehicle)
    xs, ys = -_f(vehicle, "x_seat"), _f(vehicle, "y_seat")  # seat point in paper coordinates
    body_at = lambda xi, yi: zs + xi * th + yi * ph  # noqa: E731
    susp = [body_at(x[i], y[i]) - zw[i] for i in range(4)]
    ks, cs = _f(vehicle, "k_susp"), _f(vehicle, "c_susp")
    kt, ct = _f(vehicle, "k_tyre"), _f(vehicle, "c_tyre")
    out = [
        (zh - zc, _f(vehicle, "k_head"), _f(vehicle, "c_head")),
        (zc - zb, _f(vehicle, "k_body"), _f(vehicle, "c_body")),
        (zb - body_at(xs, ys), _f(vehicle, "k_seat"), _f(vehicle, "c_seat")),
        *((susp[i], ks[i], cs[i]) for i in range(4)),
        *((zw[i] - u[i], kt[i], ct[i]) for i in range(4)),
        ((susp[1] - susp[0]) / (y[1] - y[0]), _f(vehicle, "k_arb_front"), 0.0),
        ((susp[2] - susp[3]) / (y[2] - y[3]), _f(vehicle, "k_arb_rear"), 0.0),
    ]
    return out


def reference_matrices(vehicle):
    """``(M, C, K, K_road, C_road)`` from the potential and dissipation functions.

    ``V = 1/2 sum k e^2`` and ``D = 1/2 sum c e'^2`` with each elongation ``e`` linear in (q, u):
    the Jacobians are read off by unit perturbations (exact for a linear map).
    """
    n, m = 10, 4
    base = _elongations(vehicle, np.zeros(n), np.zeros(m))
    k = np.array([float(e[1]) for e in base])
    c = np.array([float(e[2]) for e in base])
    J_q = np.array(
        [[e[0] for e in _elongations(vehicle, np.eye(n)[j], np.zeros(m))] for j in range(n)]
    ).T
    J_u = np.array(
        [[e[0] for e in _elongations(vehicle, np.zeros(n), np.eye(m)[j])] for j in range(m)]
    ).T
    K = J_q.T @ np.diag(k) @ J_q
    C = J_q.T @ np.diag(c) @ J_q
    K_road = -J_q.T @ np.diag(k) @ J_u
    C_road = -J_q.T @ np.diag(c) @ J_u
    mass = [
        _f(vehicle, "m_head"),
        _f(vehicle, "m_body"),
        _f(vehicle, "m_seat"),
        _f(vehicle, "m_sprung"),
        _f(vehicle, "I_pitch"),
        _f(vehicle, "I_roll"),
        *_f(vehicle, "m_unsprung"),
    ]
    return np.diag(np.array(mass, dtype=float)), C, K, K_road, C_road


def reference_outputs(vehicle, q, qd, qdd, u, ud):
    """Every channel from its definition, as a dict of arrays (trailing axis = DOF / wheel)."""
    x, y = corner_xy(vehicle)
    kt, ct = _f(vehicle, "k_tyre"), _f(vehicle, "c_tyre")
    out = {
        "head_acc": qdd[..., 0],
        "body_acc": qdd[..., 1],
        "seat_acc": qdd[..., 2],
        "bounce": q[..., 3],
        "pitch": q[..., 4],
        "roll": q[..., 5],
        "z_head": q[..., 0],
        "z_body": q[..., 1],
        "z_seat": q[..., 2],
        "bounce_acc": qdd[..., 3],
        "pitch_acc": qdd[..., 4],
        "roll_acc": qdd[..., 5],
        # Seat attachment point on the body, x_seat forward (paper x rearward): docs/model.md.
        "floor_acc": qdd[..., 3]
        - _f(vehicle, "x_seat") * qdd[..., 4]
        + _f(vehicle, "y_seat") * qdd[..., 5],
    }
    # Seat-pad accelerometer h_seat above the CG, along the body's forward and right axes:
    # rigid-body acceleration of that point plus the gravity component along the tilted axis.
    h = _f(vehicle, "h_seat")
    out["seat_acc_x"] = h * qdd[..., 4] - G * q[..., 4]
    out["seat_acc_y"] = -h * qdd[..., 5] + G * q[..., 5]
    for i in range(4):
        out[f"z_wheel_{i + 1}"] = q[..., 6 + i]
        out[f"wheel_acc_{i + 1}"] = qdd[..., 6 + i]
        out[f"susp_defl_{i + 1}"] = q[..., 3] + x[i] * q[..., 4] + y[i] * q[..., 5] - q[..., 6 + i]
        out[f"tyre_force_{i + 1}"] = kt[i] * (u[..., i] - q[..., 6 + i]) + ct[i] * (
            ud[..., i] - qd[..., 6 + i]
        )
    return out


def frequency_response_reference(vehicle, freq_hz, channels=CHANNELS):
    """Complex response (n_f, n_channels, 4) to a unit road displacement under each wheel."""
    M, C, K, Kr, Cr = reference_matrices(vehicle)
    w = 2 * np.pi * np.asarray(freq_hz, dtype=float).ravel()
    jw = 1j * w[:, None, None]
    Z = K[None] - w[:, None, None] ** 2 * M[None] + jw * C[None]
    q = np.linalg.solve(Z, Kr[None] + jw * Cr[None])  # (n_f, 10, 4)
    qd, qdd = jw * q, jw**2 * q
    eye = np.broadcast_to(np.eye(4), q.shape[:1] + (4, 4))
    # Put the wheel-input axis first so the trailing axis is the DOF / wheel one.
    t = lambda a: np.moveaxis(a, -1, 1)  # noqa: E731
    out = reference_outputs(vehicle, t(q), t(qd), t(qdd), t(eye), t(jw * eye))
    return np.stack([out[c] for c in channels], axis=1)


def track_response_reference(vehicle, freq_hz, speed, channels=CHANNELS):
    """Responses (n_f, n_channels, 2) to the left and right tracks, the rear delayed by L / v."""
    h = frequency_response_reference(vehicle, freq_hz, channels)
    L = float(_f(vehicle, "l_front") + _f(vehicle, "l_rear"))
    e = np.exp(-2j * np.pi * np.asarray(freq_hz, dtype=float).ravel() * L / speed)[:, None]
    return np.stack([h[..., 0] + e * h[..., 3], h[..., 1] + e * h[..., 2]], axis=-1)


def stationary_rms_reference(
    vehicle, road, speed, channels, weightings=None, *, n=20000, coherence=None
):
    """R.m.s. on an ISO 8608 road by a dense Simpson rule in ln f over the road band.

    Arguments:
        vehicle, road (ISO8608Road: gd_n0 at n0 = 0.1 cycles/m, waviness, n_min, n_max,
            tracks), speed (m/s).
        channels: names; weightings: ISO weighting name or None per channel.
        coherence: callable n -> coherency of the two tracks (for ``tracks="coherent"``).
    """
    from scipy.integrate import simpson

    from ride_jax import weighting  # the weighting filters are tested separately (test_weighting)

    x = np.linspace(np.log(road.n_min * speed), np.log(road.n_max * speed), n + 1)
    f = np.exp(x)
    h = track_response_reference(vehicle, f, speed, channels)
    nsp = f / speed
    g = float(road.gd_n0) * (nsp / 0.1) ** (-float(road.waviness)) / speed  # ISO 8608 eq. (1)
    a, b = h[..., 0], h[..., 1]
    if road.tracks == "identical":
        s = np.abs(a + b) ** 2
    else:
        gam = np.zeros_like(nsp) if road.tracks == "independent" else coherence(nsp)
        s = np.abs(a) ** 2 + np.abs(b) ** 2 + 2 * gam[:, None] * np.real(a * np.conj(b))
    weightings = weightings or (None,) * len(channels)
    if isinstance(weightings, str):
        weightings = (weightings,) * len(channels)
    out = []
    for i, wname in enumerate(weightings):
        w2 = 1.0 if wname is None else np.asarray(weighting(wname, f)) ** 2
        out.append(np.sqrt(simpson(w2 * g * s[:, i] * f, x=x)))
    return np.array(out)


def static_state_reference(vehicle, u0):
    """State [q, 0] of static equilibrium on road heights u0 (4,)."""
    M, C, K, Kr, Cr = reference_matrices(vehicle)
    q0 = np.linalg.solve(K, Kr @ np.asarray(u0, dtype=float))
    return np.concatenate([q0, np.zeros(10)])


def lsim_reference(vehicle, t, U, channels=CHANNELS, x0=None, Ud=None):
    """Time histories (n, n_channels) by ``scipy.signal.lsim`` of the reference model.

    The road ``U`` (n, 4) is linear between samples; its velocity is the slope of each step,
    which lsim's own linear interpolation reproduces only without tyre damping, so a design
    with ``c_tyre > 0`` should be compared elsewhere, or given its exact road velocity ``Ud``
    (n, 4). Starts from static equilibrium on U[0] unless ``x0`` is given.
    """
    M, C, K, Kr, Cr = reference_matrices(vehicle)
    m_inv = np.linalg.inv(M)
    A = np.block([[np.zeros((10, 10)), np.eye(10)], [-m_inv @ K, -m_inv @ C]])
    B = np.block([[np.zeros((10, 8))], [m_inv @ Kr, m_inv @ Cr]])
    U = np.asarray(U, dtype=float)
    t = np.asarray(t, dtype=float)
    Ud = np.gradient(U, t, axis=0) if Ud is None else np.asarray(Ud, dtype=float)
    x0 = static_state_reference(vehicle, U[0]) if x0 is None else x0
    _, _, X = scipy.signal.lsim(
        scipy.signal.StateSpace(A, B, np.eye(20), np.zeros((20, 8))), np.hstack([U, Ud]), t, X0=x0
    )
    X = X.reshape(len(t), 20)
    q, qd = X[:, :10], X[:, 10:]
    qdd = (-K @ q.T - C @ qd.T + Kr @ U.T + Cr @ Ud.T).T @ m_inv.T
    out = reference_outputs(vehicle, q, qd, qdd, U, Ud)
    return np.stack([out[c] for c in channels], axis=1)


def central_difference(f, x0, scale=None):
    """Central difference of a scalar function with step sqrt(eps) x scale (relative)."""
    scale = abs(x0) if scale is None else scale
    h = np.sqrt(np.finfo(float).eps) * scale
    return (f(x0 + h) - f(x0 - h)) / (2 * h)


def bump_stops_reference(vehicle, t, U, gap, k_stop, channels=CHANNELS):
    """Time histories (n, n_channels) of the reference model with linear bump stops.

    The stop of corner i pushes body and wheel apart with ``k_stop max(-e_i - gap, 0)``, ``e_i``
    the suspension extension; its generalised force is that times ``de_i/dq`` (from
    ``_elongations``). The road is linear between the samples of ``U`` (n, 4), each interval
    integrated by scipy's DOP853 (rtol 1e-10), the car starting in static equilibrium on U[0];
    outputs at the samples with the road rate taken by central differences (as ride_jax samples
    it). The stops must be open at rest (``gap >= 0``).
    """
    from scipy.integrate import solve_ivp

    M, C, K, Kr, Cr = reference_matrices(vehicle)
    m_inv = 1.0 / np.diag(M)
    zero = np.zeros(4)
    S = np.array(
        [
            [_elongations(vehicle, np.eye(10)[j], zero)[3 + i][0] for j in range(10)]
            for i in range(4)
        ]
    )
    t, U = np.asarray(t, dtype=float), np.asarray(U, dtype=float)
    dt = t[1] - t[0]
    slope = np.diff(U, axis=0) / dt

    def force(q, qd, u, ud):
        e = q @ S.T
        stop = k_stop * np.maximum(-e - gap, 0.0)
        return -q @ K.T - qd @ C.T + u @ Kr.T + ud @ Cr.T + stop @ S

    def rhs(tt, x, k):
        u = U[k] + (tt - t[k]) * slope[k]
        return np.concatenate([x[10:], force(x[:10], x[10:], u, slope[k]) * m_inv])

    X = [static_state_reference(vehicle, U[0])]
    for k in range(len(t) - 1):
        sol = solve_ivp(
            rhs, (t[k], t[k + 1]), X[-1], method="DOP853", rtol=1e-10, atol=1e-12, args=(k,)
        )
        X.append(sol.y[:, -1])
    X = np.array(X)
    q, qd = X[:, :10], X[:, 10:]
    Ud = np.gradient(U, t, axis=0)
    qdd = force(q, qd, U, Ud) * m_inv
    out = reference_outputs(vehicle, q, qd, qdd, U, Ud)
    out.update(
        {f"bump_stop_force_{i + 1}": k_stop * np.maximum(-(q @ S[i]) - gap, 0.0) for i in range(4)}
    )
    return np.stack([out[c] for c in channels], axis=1)
