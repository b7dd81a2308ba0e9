"""Model calibration: vehicle parameters from measured time histories, by least squares.

The differentiable simulator is driven by the road under the wheels, the car starting at rest on
it as :func:`ride_jax.simulate` starts it: for a linear vehicle the exact first-order-hold
discretisation of ``ride_jax._response.simulate``, for one with stops, lift-off, damper tables or
semi-active damping the Tsit5 stepping of ``ride_jax._response.nonlinear`` (its substeps chosen
once per fit, from the stiffest design the bounds allow, so that every iterate is resolved).
The chosen parameters are moved until its channels match the measured ones. Each channel's
residual is divided by the measured channel's r.m.s. (or multiplied by a given weight), so
channels of different units count alike.

The search runs in an unconstrained ``z``: ``p = lower + (upper - lower) sigmoid(z)`` on a linear
range and ``log p`` the same on a log range (:func:`ride_jax._design.space.to_design`), so every
iterate is inside its bounds and positive values are searched in log space. The solver is
optimistix's Levenberg-Marquardt. The standard errors are the usual ones of nonlinear least
squares: ``cov(p) = s^2 (J_p^T J_p)^-1``, ``s^2 = |r|^2 / (N - d)``, with ``J_p = J_z dz/dp``
the Jacobian of the residuals in the physical parameters at the optimum (the chain rule through
the bounded transform, evaluated by forward differentiation in ``p``). They assume independent
residuals of equal variance (white sensor noise); coloured noise makes them too small.

The whole fit (solve, Jacobian, residuals) is one compiled program per problem (channels,
parameters, number of samples): new measurements of the same shape reuse it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import _programs
from .._checks import warn_if_float32
from .._model.assembly import channel_names
from .._response import nonlinear
from .._response.nonlinear import is_nonlinear
from .._response.simulate import histories_from_inputs
from .._road.crg import crg_for_vehicle
from .._road.roads import Road
from .._road.wheel_inputs import wheel_inputs as road_wheel_inputs
from .._vehicle.vehicle import Vehicle, paper_vehicle
from .space import Parameter, from_design, parameters, to_design

__all__ = ["FitResult", "fit", "CORRELATION_WARNING"]

CORRELATION_WARNING = 0.95  # |corr| above this: the pair is not identifiable from these channels
GEOMETRY_FIELDS = ("l_front", "l_rear")  # move the rear wheels' delay behind the front ones


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit`.

    Attributes:
        names: the fitted parameters' labels, in order.
        estimates: {name: value} at the optimum, the field's unit.
        std_errors: {name: standard error}, same units (inf where the Jacobian is singular).
        correlation: (d, d) correlation matrix of the estimates.
        residual_rms: {channel: r.m.s. of fitted - measured over ``t >= t_start``}, channel unit.
        converged: True when the solver met its tolerances.
        reason: the solver's word on how it stopped ("converged", "max_steps_reached", ...).
        steps: solver steps taken.
        vehicle: the base vehicle with the estimates set.
        t: (n,) times, s.
        measured: {channel: (n,) measured history}, the channel's unit.
        fitted: {channel: (n,) history of the fitted vehicle}.
        warnings: one line per parameter pair with ``|correlation| > 0.95`` and per estimate
            at a bound.
    """

    names: tuple[str, ...]
    estimates: dict[str, float]
    std_errors: dict[str, float]
    correlation: np.ndarray
    residual_rms: dict[str, float]
    converged: bool
    reason: str
    steps: int
    vehicle: Vehicle
    t: np.ndarray
    measured: dict[str, np.ndarray]
    fitted: dict[str, np.ndarray]
    warnings: tuple[str, ...]

    def interval(self, name: str, level: float = 0.95) -> tuple[float, float]:
        """The normal-approximation confidence interval of one estimate."""
        from scipy.stats import norm

        half = float(norm.ppf(0.5 + level / 2)) * self.std_errors[name]
        return self.estimates[name] - half, self.estimates[name] + half


# --- the traced core -----------------------------------------------------------------------------


def _with_values(vehicle: Vehicle, params: tuple[Parameter, ...], p: jax.Array) -> Vehicle:
    """``vehicle`` with ``p[i]`` set into ``params[i]``'s field (its corners)."""
    values: dict[str, jax.Array] = {}
    for i, var in enumerate(params):
        if var.corner_index is not None:
            current = values.get(var.field, jnp.asarray(getattr(vehicle, var.field)))
            current = jnp.broadcast_to(current, (4,))
            values[var.field] = current.at[jnp.array(var.corner_index)].set(p[i])
        else:
            values[var.field] = p[i]
    return vehicle.replace(**values)


def _histories(problem: _Problem, vehicle: Vehicle, data) -> jax.Array:
    """(n, c) channels of ``vehicle`` on the wheel inputs ``U`` (n, 4), at rest on ``U[0]``:
    the linear model's exact discretisation, or the nonlinear one's Tsit5 substeps."""
    U, Ud, dt = data["U"], data["Ud"], data["dt"]
    if problem.substeps is None:
        return histories_from_inputs(vehicle, U, Ud, dt, problem.channels)
    return nonlinear.histories_from_inputs(vehicle, U, Ud, dt, problem.channels, problem.substeps)


class _Problem:
    """What a fit holds fixed (static): the parameters' structure, the channels and, for a
    nonlinear vehicle, the Tsit5 substeps per sample (None: the linear model)."""

    def __init__(self, params: tuple[Parameter, ...], channels: tuple[str, ...], substeps=None):
        self.params = params
        self.channels = channels
        self.substeps = substeps

    def __hash__(self):
        key = tuple((p.field, p.corner_index, p.log) for p in self.params)
        return hash((key, self.channels, self.substeps))

    def __eq__(self, other):
        return isinstance(other, _Problem) and hash(self) == hash(other)


def _residual_p(problem: _Problem, base: Vehicle, p, data):
    """Weighted residuals (N,) in physical parameters ``p``."""
    Y = _histories(problem, _with_values(base, problem.params, p), data)
    r = (Y - data["Y"]) * data["weights"][None, :] * data["mask"][:, None]
    return r.ravel()


@partial(jax.jit, static_argnames=("problem", "max_steps", "rtol", "atol", "progress"))
def _fit_jit(z0, base, data, *, problem, max_steps, rtol, atol, progress):
    import optimistix as optx

    lower, upper, log = data["lower"], data["upper"], data["log"]

    def residual_z(z, args):
        # The vehicle is closed over: optimistix maps over ``args``, which a Vehicle with unset
        # optional fields (None) does not survive.
        r = _residual_p(problem, base, to_design(z, lower, upper, log), args)
        if progress is not None:  # one host call per evaluation: the cost so far
            jax.debug.callback(progress, 0.5 * jnp.sum(r * r))
        return r

    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    sol = optx.least_squares(residual_z, solver, z0, data, max_steps=max_steps, throw=False)
    p = to_design(sol.value, lower, upper, log)
    r = _residual_p(problem, base, p, data)
    J = jax.jacfwd(lambda q: _residual_p(problem, base, q, data))(p)  # J_p = J_z dz/dp
    Y = _histories(problem, _with_values(base, problem.params, p), data)
    return p, r, J, Y, sol.result._value, sol.stats["num_steps"]


def _reason(code: int) -> str:
    import optimistix as optx

    for name, item in optx.RESULTS._name_to_item.items():
        if int(item._value) == int(code):
            return "converged" if name == "successful" else name
    return f"result {int(code)}"


# --- checks at the boundary ----------------------------------------------------------------------


def _uniform_step(t: np.ndarray) -> float:
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t must be a 1-D array of at least 3 times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t holds a non-finite time")
    if abs(t[0]) > 1e-9 * max(1.0, abs(t[-1])):
        raise ValueError(
            f"t must start at 0 s (the car starts at rest on the road at t = 0), got {t[0]!r} s"
        )
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise ValueError(
            "t must be equally spaced and increasing; got steps from "
            f"{np.min(steps):.6g} to {np.max(steps):.6g} s"
        )
    return dt


def _check_channels(measured: Mapping[str, Any], vehicle: Vehicle, n: int) -> tuple[str, ...]:
    known = nonlinear.ALL_CHANNELS if is_nonlinear(vehicle) else channel_names(vehicle)
    if not measured:
        raise ValueError(f"measured holds no channel; give any of {', '.join(known)}")
    for name, y in measured.items():
        if name not in known:
            raise ValueError(f"measured channel {name!r} is not one of {', '.join(known)}")
        y = np.asarray(y, dtype=float)
        if y.shape != (n,):
            raise ValueError(f"measured channel {name!r} has shape {y.shape}, t has ({n},)")
        if not np.all(np.isfinite(y)):
            raise ValueError(f"measured channel {name!r} holds a NaN or an infinite value")
    return tuple(measured)


def _check_params(params: tuple[Parameter, ...], vehicle: Vehicle, on_road: bool) -> None:
    for p in params:
        if not hasattr(vehicle, p.field) or getattr(vehicle, p.field) is None:
            raise ValueError(f"parameter {p.name!r}: the vehicle has no {p.field}")
        if on_road and p.field in GEOMETRY_FIELDS:
            raise ValueError(
                f"parameter {p.name!r} moves the rear wheels' road input; fit it on measured "
                "wheel inputs (wheel_inputs=, or road_1..road_4 in the file) instead of a road"
            )


def _substeps(base: Vehicle, params: tuple[Parameter, ...], dt: float) -> int | None:
    """Tsit5 steps per sample that resolve every design in the bounds' box (None: linear).

    The substeps follow the fastest rate of the stiffest element (``ride_jax._response.
    nonlinear``), which grows with each stiffness and damping and falls with each mass: it is
    largest at a corner of the box. All 2^d corners for d <= 10 parameters, else the box's two
    ends and each parameter alone at either bound.
    """
    if not is_nonlinear(base):
        return None
    d = len(params)
    lower = np.array([q.lower for q in params])
    upper = np.array([q.upper for q in params])
    if d <= 10:
        picks = np.array(np.meshgrid(*[[0, 1]] * d, indexing="ij")).reshape(d, -1).T
    else:
        picks = np.concatenate([np.zeros((1, d)), np.ones((1, d)), np.eye(d), 1 - np.eye(d)])
    values = jnp.asarray(np.where(picks, upper, lower))
    batch = jax.vmap(lambda p: _with_values(base, params, p))(values)  # one design a corner
    return nonlinear.resolving_substeps(batch, dt)


def _weights(channels, Y: np.ndarray, mask: np.ndarray, weights) -> np.ndarray:
    w = np.empty(len(channels))
    weights = dict(weights or {})
    unknown = sorted(set(weights) - set(channels))
    if unknown:
        raise ValueError(f"weights name {unknown[0]!r}, not a fitted channel")
    for i, c in enumerate(channels):
        if c in weights:
            w[i] = float(weights[c])
            if not (math.isfinite(w[i]) and w[i] > 0):
                raise ValueError(f"weight of {c} must be > 0 and finite, got {weights[c]!r}")
        else:
            rms = float(np.sqrt(np.mean(Y[mask, i] ** 2)))
            if not rms > 0:
                raise ValueError(
                    f"measured channel {c!r} is zero over the fitted window; drop it or give "
                    "it a weight"
                )
            w[i] = 1.0 / rms
    return w


def _inputs(vehicle, road, wheel_inputs, speed, key, n, dt) -> tuple[np.ndarray, np.ndarray]:
    """Wheel heights U (n, 4) and their central-difference velocities (held before t = 0)."""
    if (road is None) == (wheel_inputs is None):
        raise ValueError("give either road (with speed) or wheel_inputs (n, 4), not both")
    if wheel_inputs is not None:
        U_ext = np.asarray(wheel_inputs, dtype=float)
        if U_ext.shape != (n, 4):
            raise ValueError(f"wheel_inputs must have shape ({n}, 4), got {U_ext.shape}")
        if not np.all(np.isfinite(U_ext)):
            raise ValueError("wheel_inputs holds a NaN or an infinite value")
        U_ext = np.concatenate([U_ext[:1], U_ext, 2 * U_ext[-1:] - U_ext[-2:-1]])
    else:
        if not isinstance(road, Road):
            raise ValueError(f"road must be a ride_jax.Road, got {type(road).__name__}")
        if speed is None:
            raise ValueError("a fit on a road needs its speed, m/s")
        road = crg_for_vehicle(road, vehicle)
        t = np.arange(n + 1) * dt
        U = np.asarray(road_wheel_inputs(road, vehicle, speed=speed, t=t, key=key), dtype=float)
        U_ext = np.concatenate([U[:1], U])
    return U_ext[1:-1], (U_ext[2:] - U_ext[:-2]) / (2 * dt)


def _warnings(names, estimates, params, corr) -> tuple[str, ...]:
    out = []
    d = len(names)
    for i in range(d):
        for j in range(i + 1, d):
            if abs(corr[i, j]) > CORRELATION_WARNING:
                out.append(
                    f"{names[i]} and {names[j]} correlate at {corr[i, j]:+.3f}: not separately "
                    "identifiable from these channels (fix one, or measure another channel)"
                )
    for p in params:
        x = estimates[p.name]
        span = math.log(p.upper / p.lower) if p.log else p.upper - p.lower
        near = min(
            (math.log(x / p.lower) if p.log else x - p.lower),
            (math.log(p.upper / x) if p.log else p.upper - x),
        )
        if near < 1e-3 * span:
            out.append(f"{p.name} = {x:.6g} is at a bound of {p.lower:g}:{p.upper:g}; widen it")
    return tuple(out)


# --- the entry point -----------------------------------------------------------------------------


def fit(
    measured: Mapping[str, Any],
    vary: Sequence[Parameter | str] | Parameter | str,
    *,
    t: Any,
    vehicle: Vehicle | None = None,
    road: Road | None = None,
    speed: float | None = None,
    key: jax.Array | None = None,
    wheel_inputs: Any = None,
    t_start: float = 0.0,
    weights: Mapping[str, float] | None = None,
    max_steps: int = 100,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    progress: Callable[[float], None] | None = None,
) -> FitResult:
    """Estimate vehicle parameters from measured time histories by nonlinear least squares.

    Arguments:
        measured: {channel: (n,) history} with names from :data:`ride_jax.CHANNELS`
            (``seat_acc``, ``body_acc``, ``bounce_acc``, ``pitch_acc``, ``floor_acc``, ...), SI;
            for a nonlinear vehicle also :data:`ride_jax.NONLINEAR_CHANNELS` (a damper's
            measured force, a load cell's tyre load).
        vary: the parameters to estimate with their bounds: :class:`~ride_jax.Parameter` or
            ``"NAME=LO:HI[:log]"`` (the sweep's spelling; log by default where ``LO > 0``).
        t: (n,) sample times, s, equally spaced from 0.
        vehicle: base design; its other fields stay fixed (default: the paper's vehicle). Its
            current values start the search (clipped 1 % inside the bounds).
        road: the road driven (as for :func:`ride_jax.simulate`); or give ``wheel_inputs``.
        speed: forward speed on ``road``, m/s.
        key: JAX PRNG key of an ISO 8608 road.
        wheel_inputs: (n, 4) measured road heights under the wheels at ``t``, m (instead of
            ``road``).
        t_start: residuals from this time on, s (skips a lead-in).
        weights: {channel: weight} replacing ``1 / r.m.s.`` of the measured channel.
        max_steps: Levenberg-Marquardt steps at most.
        rtol: the solver's relative tolerance on the step in ``z`` and on the cost.
        atol: its absolute tolerance on the same.
        progress: called on the host with the cost ``|r|^2 / 2`` at each evaluation (a
            static argument: each new function compiles the program again).

    Returns:
        :class:`FitResult`.

    Raises:
        ValueError: for unequal or non-zero-based times, an unknown or non-finite channel, a
            channel that is zero over the window without a weight, a bad parameter, or fewer
            residuals than parameters.

    Warns:
        UserWarning: without ``jax_enable_x64`` (JAX's float32 default): the tolerances and
            the covariance are float64's.
    """
    warn_if_float32(
        "rj.fit", "its tolerances (rtol 1e-8) and the standard errors' (J^T J)^-1 want float64"
    )
    base = paper_vehicle() if vehicle is None else vehicle
    if not isinstance(base, Vehicle) or base.batch_shape:
        raise ValueError("vehicle must be a single ride_jax.Vehicle")
    params = parameters(vary)
    t = np.asarray(t, dtype=float)
    dt = _uniform_step(t)
    n = t.size
    channels = _check_channels(measured, base, n)
    _check_params(params, base, road is not None)
    t_start = float(t_start)
    mask = t >= t_start - 1e-9 * dt
    if int(mask.sum()) * len(channels) <= len(params):
        raise ValueError(
            f"t_start = {t_start:g} s leaves {int(mask.sum())} samples: too few for "
            f"{len(params)} parameters"
        )
    Y = np.stack([np.asarray(measured[c], dtype=float) for c in channels], axis=1)
    w = _weights(channels, Y, mask, weights)
    U, Ud = _inputs(base, road, wheel_inputs, speed, key, n, dt)
    lower = np.array([p.lower for p in params])
    upper = np.array([p.upper for p in params])
    log = np.array([p.log for p in params])
    start = np.array(
        [
            np.mean(np.broadcast_to(getattr(base, p.field), (4,))[list(p.corner_index)])
            if p.corner_index is not None
            else float(getattr(base, p.field))
            for p in params
        ]
    )
    z0 = from_design(jnp.asarray(start), lower, upper, log)
    data = {
        "U": jnp.asarray(U),
        "Ud": jnp.asarray(Ud),
        "Y": jnp.asarray(Y),
        "weights": jnp.asarray(w),
        "mask": jnp.asarray(mask, dtype=float),
        "dt": jnp.asarray(dt),
        "lower": jnp.asarray(lower),
        "upper": jnp.asarray(upper),
        "log": jnp.asarray(log),
    }
    static = dict(
        problem=_Problem(params, channels, _substeps(base, params, dt)),
        max_steps=int(max_steps),
        rtol=float(rtol),
        atol=float(atol),
        progress=progress,
    )
    # optimistix (and equinox under it) imported before the trace: imported inside it, on jax
    # 0.12 its context managers join the tracing context, and the second fit traces again.
    import optimistix  # noqa: F401

    p, r, J, Yfit, code, steps = _programs.call(_fit_jit, (z0, base, data), static)
    p, r, J = np.asarray(p), np.asarray(r), np.asarray(J)
    names = tuple(q.name for q in params)
    dof = int(mask.sum()) * len(channels) - len(params)
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        corr = cov / np.outer(se, se)
    except np.linalg.LinAlgError:
        se = np.full(len(params), np.inf)
        corr = np.full((len(params), len(params)), np.nan)
    estimates = {name: float(v) for name, v in zip(names, p, strict=True)}
    Yfit = np.asarray(Yfit)
    resid = Yfit[mask] - Y[mask]
    return FitResult(
        names=names,
        estimates=estimates,
        std_errors={name: float(v) for name, v in zip(names, se, strict=True)},
        correlation=corr,
        residual_rms={c: float(np.sqrt(np.mean(resid[:, i] ** 2))) for i, c in enumerate(channels)},
        converged=int(code) == 0,
        reason=_reason(int(code)),
        steps=int(steps),
        vehicle=_with_values(base, params, jnp.asarray(p)),
        t=t,
        measured={c: Y[:, i] for i, c in enumerate(channels)},
        fitted={c: Yfit[:, i] for i, c in enumerate(channels)},
        warnings=_warnings(names, estimates, params, corr),
    )
