"""International Roughness Index (IRI) of a longitudinal profile: the golden quarter-car.

ASTM E1926 (Standard Practice for Computing International Roughness Index of Roads from
Longitudinal Profile Measurements) and Sayers (1995, "On the calculation of International
Roughness Index from longitudinal road profile", Transportation Research Record 1501): the
"golden car", a quarter-car with parameters per unit sprung mass ``k1 = kt/ms = 653 s^-2``,
``k2 = ks/ms = 63.3 s^-2``, ``c = cs/ms = 6 s^-1``, ``mu = mu/ms = 0.15``, driven at 80 km/h over
the profile smoothed by a 250 mm moving average. The IRI is the mean rectified suspension
velocity divided by the speed (m/m; reported as m/km = mm/m).

The standard's state-transition formulation: the profile's slope (of the moving average) drives
the exact zero-order-hold discretisation ``x_{i+1} = ST x_i + PR u_i`` of the car, with
``ST = expm(A dx / v)`` and ``PR = A^-1 (ST - I) B``; the states are the slopes of the sprung and
unsprung masses and their rates, started at the profile's average slope over its first 11 m
(0.5 s at 80 km/h), as the standard does.

An irregularly sampled profile is taken as measured, linear between its points. The slope of
its 250 mm moving average, ``(z(s + 0.25) - z(s)) / 0.25``, is then linear between the points
and the points less 0.25 m, and the car is discretised exactly on each such interval (its own
``expm(A h / v)`` and the input terms of a linear ramp over ``h``); the rectified rate is
integrated by the trapezoid rule on sub-steps of at most :data:`IRREGULAR_SUBSTEP_M`.

By segment (:func:`iri_segments`) the car runs once over the whole profile and each segment's
IRI is its share: the rectified slope accumulated over the segment divided by its length (a car
restarted per segment would add a start transient to each).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

__all__ = ["GOLDEN_CAR", "IRREGULAR_SUBSTEP_M", "iri", "iri_segments"]

GOLDEN_CAR = {"k1": 653.0, "k2": 63.3, "c": 6.0, "mu": 0.15}
_SPEED = 80 / 3.6  # m/s
_BASE = 0.25  # m, moving-average base length
_START = 11.0  # m, initial-slope length
# Longest sub-step of the irregular path's trapezoid rule, m: the rectified rate's error is then
# far below the 0.5 % a segment is reported to (the golden car's fastest mode, ~10 Hz, spans
# 2.2 m at 80 km/h).
IRREGULAR_SUBSTEP_M = 0.025


def golden_car_matrices(k1=653.0, k2=63.3, c=6.0, mu=0.15) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the golden car, states ``[zs, zs', zu, zu']``, input the road height."""
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k2, -c, k2, c],
            [0.0, 0.0, 0.0, 1.0],
            [k2 / mu, c / mu, -(k1 + k2) / mu, -c / mu],
        ]
    )
    b = np.array([0.0, 0.0, 0.0, k1 / mu])
    return a, b


def _checked(x, z) -> tuple[np.ndarray, np.ndarray, bool, bool]:
    """``(x, z as (N, k), one track given, equally spaced)``, validated."""
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    single = z.ndim == 1
    z = z.reshape(z.shape[0], -1) if z.ndim else z
    if x.ndim != 1 or z.ndim != 2 or x.shape[0] != z.shape[0] or x.shape[0] < 3:
        raise ValueError(
            f"iri: x must be (N,), N >= 3, and z (N,) or (N, k), got {x.shape}, {z.shape}"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise ValueError("iri: the profile contains NaN or infinite values")
    if not np.all(np.diff(x) > 0):
        raise ValueError("iri: x must be strictly increasing")
    length = x[-1] - x[0]
    if length < _START + _BASE:
        raise ValueError(f"iri: the profile is {length:.4g} m long; the IRI needs >= 11.25 m")
    dx = float(x[1] - x[0])
    uniform = bool(np.allclose(np.diff(x), dx, rtol=1e-6, atol=1e-12))
    return x, z, single, uniform


def _uniform_steps(x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The standard's recursion: ``(step starts (m,), step lengths (m,), |zs' - zu'| (m, k))``."""
    dx = float(x[1] - x[0])
    k = max(1, int(round(_BASE / dx)))  # samples in the moving-average base
    slope = (z[k:] - z[:-k]) / (k * dx)  # slope of the 250 mm moving average
    a, b = golden_car_matrices(**GOLDEN_CAR)
    st = scipy.linalg.expm(a * dx / _SPEED)
    pr = np.linalg.solve(a, (st - np.eye(4)) @ b)
    i11 = int(round(_START / dx))
    z0 = (z[i11] - z[0]) / (i11 * dx)  # average slope over the first 11 m
    state = np.zeros((4, z.shape[1]))
    state[0] = state[2] = z0
    rectified = np.empty_like(slope)
    for i, u in enumerate(slope):  # the recursion of ASTM E1926 (a 4-state linear filter)
        state = st @ state + pr[:, None] * u[None, :]
        rectified[i] = np.abs(state[0] - state[2])
    starts = x[0] + dx * np.arange(slope.shape[0])
    return starts, np.full(slope.shape[0], dx), rectified


def _ramp_terms(h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation over distances ``h`` (m,) of the car driven by a ramp ``u0 + (u1 -
    u0) s / h``: ``x(h) = Phi x0 + G0 u0 + G1 (u1 - u0)``, (m, 4, 4), (m, 4) and (m, 4).

    In the car's modes (``A = V diag(lam) V^-1``, four distinct poles): ``Phi = expm(A tau)``,
    ``G0 = A^-1 (Phi - I) B`` and ``G1 = (A^-2 (Phi - I) - tau A^-1) B / tau`` with ``tau = h /
    v``, the integrals of ``expm(A (tau - s)) B`` times 1 and ``s / tau`` over the step."""
    a, b = golden_car_matrices(**GOLDEN_CAR)
    lam, vec = np.linalg.eig(a)
    b_modal = np.linalg.solve(vec, b)
    tau = (h / _SPEED)[:, None]
    grow = np.expm1(lam * tau)  # e^(lam tau) - 1, accurate for short steps
    phi = np.einsum("ij,mj,jk->mik", vec, grow + 1.0, np.linalg.inv(vec))
    g0 = (grow / lam * b_modal) @ vec.T
    g1 = ((grow / lam**2 - tau / lam) / tau * b_modal) @ vec.T
    return phi.real, g0.real, g1.real


def _irregular_steps(
    x: np.ndarray, z: np.ndarray, edges: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The car on the piecewise-linear profile, exact per interval: ``(sub-step starts (m,),
    lengths (m,), trapezoid means of |zs' - zu'| over each (m, k))``; sub-steps also break at
    ``edges`` (segment boundaries)."""
    end = x[-1] - _BASE
    knots = np.concatenate([x, x - _BASE, edges])
    knots = np.unique(knots[(knots >= x[0]) & (knots <= end)])
    pieces = np.maximum(1, np.ceil(np.diff(knots) / IRREGULAR_SUBSTEP_M).astype(int))
    fine = [knots[:1]]
    for lo, hi, p in zip(knots[:-1], knots[1:], pieces, strict=True):
        fine.append(lo + (hi - lo) * np.arange(1, p + 1) / p)
    s = np.concatenate(fine)
    s[-1] = end
    h = np.diff(s)

    def height(p):
        return np.stack([np.interp(p, x, col) for col in z.T], axis=-1)

    u = (height(s + _BASE) - height(s)) / _BASE  # linear between the knots: exact
    z0 = (height(np.array([x[0] + _START]))[0] - z[0]) / _START
    phi, g0, g1 = _ramp_terms(h)
    state = np.zeros((4, z.shape[1]))
    state[0] = state[2] = z0
    rate = np.empty((s.shape[0], z.shape[1]))
    rate[0] = np.abs(state[0] - state[2])
    for i in range(h.shape[0]):
        state = phi[i] @ state + g0[i][:, None] * u[i][None, :] + g1[i][:, None] * (u[i + 1] - u[i])
        rate[i + 1] = np.abs(state[0] - state[2])
    return s[:-1], h, 0.5 * (rate[:-1] + rate[1:])


def _steps(x, z, edges=None):
    x, z, single, uniform = _checked(x, z)
    if uniform:
        return single, uniform, *_uniform_steps(x, z)
    edges = np.zeros(0) if edges is None else edges(x)
    return single, uniform, *_irregular_steps(x, z, edges)


def iri(x, z) -> np.ndarray:
    """International Roughness Index of one or more longitudinal profiles, m/km.

    Arguments:
        x: (N,) strictly increasing distances, m. Equally spaced: the standard's recursion;
            irregular: the profile linear between its points, the car discretised exactly on
            each interval (see the module docstring), no resampling.
        z: (N,) or (N, k) heights, m (k tracks, e.g. left and right wheel paths).

    Returns:
        IRI in m/km (= mm/m), a float for (N,) heights or (k,) per track.

    Raises:
        ValueError: for x not increasing, NaN, or a profile shorter than 11 m plus the 250 mm
            base.
    """
    single, uniform, _, h, rectified = _steps(x, z)
    if uniform:
        out = 1000.0 * rectified.sum(axis=0) / rectified.shape[0]
    else:
        out = 1000.0 * (h[:, None] * rectified).sum(axis=0) / h.sum()
    return float(out[0]) if single else out


def iri_segments(x, z, segment_m: float) -> list[dict]:
    """IRI of consecutive segments of ``segment_m`` from the first sample, m/km.

    The golden car runs once over the whole profile (started as :func:`iri` starts it) and each
    segment reports its share: the rectified slope accumulated over the segment divided by the
    segment's length. The last segment ends where the evaluated profile ends (its last point
    less the 250 mm base) and may be shorter.

    Arguments:
        x, z: as :func:`iri` (equally spaced or irregular).
        segment_m: segment length, m (> 0 and finite). On an equally spaced profile a step
            belongs to the segment holding its start, so a length that is a multiple of the step
            partitions it exactly.

    Returns:
        one dict per segment: ``start_m`` and ``end_m`` (distances in ``x``'s frame, m) and
        ``iri_m_per_km``: a float for (N,) heights, a list per track for (N, k).

    Raises:
        ValueError: as :func:`iri`, or a segment length that is not > 0 and finite, or one that
            gives more than 10^6 segments.
    """
    length = float(segment_m)
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"segment_m must be > 0 m and finite, got {segment_m!r}")
    x_arr = np.asarray(x, dtype=float)
    if x_arr.ndim == 1 and x_arr.size > 1 and (x_arr[-1] - x_arr[0]) / length > 1e6:
        raise ValueError(
            f"segment_m = {length:g} m gives over 10^6 segments on "
            f"{x_arr[-1] - x_arr[0]:.6g} m of profile"
        )

    def edges(xs):
        return xs[0] + length * np.arange(1, int((xs[-1] - xs[0]) // length) + 1)

    single, _, starts, h, rectified = _steps(x, z, edges)
    x0 = float(x_arr[0])
    # A small tolerance: a start computed as x0 + i dx lands on an edge up to rounding.
    index = np.floor((starts - x0) / length + 1e-9).astype(int)
    end_all = float(starts[-1] + h[-1])
    rows = []
    for j in np.unique(index):
        sel = index == j
        share = 1000.0 * (h[sel, None] * rectified[sel]).sum(axis=0) / h[sel].sum()
        value = float(share[0]) if single else [float(v) for v in share]
        start = x0 + float(j) * length
        rows.append(
            {"start_m": start, "end_m": float(min(start + length, end_all)), "iri_m_per_km": value}
        )
    return rows
