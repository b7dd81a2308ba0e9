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
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["GOLDEN_CAR", "iri"]

GOLDEN_CAR = {"k1": 653.0, "k2": 63.3, "c": 6.0, "mu": 0.15}
_SPEED = 80 / 3.6  # m/s
_BASE = 0.25  # m, moving-average base length
_START = 11.0  # m, initial-slope length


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


def iri(x, z) -> np.ndarray:
    """International Roughness Index of one or more longitudinal profiles, m/km.

    Arguments:
        x: (N,) distances, m, equally spaced (a measured profile: resample first).
        z: (N,) or (N, k) heights, m (k tracks, e.g. left and right wheel paths).

    Returns:
        IRI in m/km (= mm/m), a float for (N,) heights or (k,) per track.

    Raises:
        ValueError: for unequal spacing, NaN, or a profile shorter than 11 m plus the 250 mm base.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    single = z.ndim == 1
    z = z.reshape(z.shape[0], -1)
    if x.ndim != 1 or x.shape[0] != z.shape[0] or x.shape[0] < 3:
        raise ValueError(
            f"iri: x must be (N,), N >= 3, and z (N,) or (N, k), got {x.shape}, {z.shape}"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise ValueError("iri: the profile contains NaN or infinite values")
    dx = float(x[1] - x[0])
    if not (dx > 0 and np.allclose(np.diff(x), dx, rtol=1e-6, atol=1e-12)):
        raise ValueError("iri: x must be equally spaced and increasing (resample the profile)")
    length = x[-1] - x[0]
    if length < _START + _BASE:
        raise ValueError(f"iri: the profile is {length:.4g} m long; the IRI needs >= 11.25 m")
    k = max(1, int(round(_BASE / dx)))  # samples in the moving-average base
    slope = (z[k:] - z[:-k]) / (k * dx)  # slope of the 250 mm moving average
    a, b = golden_car_matrices(**GOLDEN_CAR)
    st = scipy.linalg.expm(a * dx / _SPEED)
    pr = np.linalg.solve(a, (st - np.eye(4)) @ b)
    i11 = int(round(_START / dx))
    z0 = (z[i11] - z[0]) / (i11 * dx)  # average slope over the first 11 m
    state = np.zeros((4, z.shape[1]))
    state[0] = state[2] = z0
    total = np.zeros(z.shape[1])
    for u in slope:  # the recursion of ASTM E1926 (a 4-state linear filter, cheap in numpy)
        state = st @ state + pr[:, None] * u[None, :]
        total += np.abs(state[0] - state[2])
    out = 1000.0 * total / slope.shape[0]
    return float(out[0]) if single else out
