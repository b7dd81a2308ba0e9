"""Occupational and health exposure to whole-body vibration: daily exposure A(8) and VDV against
the EU Directive 2002/44/EC action and limit values, the ISO 2631-1 Annex B caution zones for the
same exposure time, the motion sickness dose value (ISO 2631-1 clause 9 and Annex D) and the
exponential running r.m.s. (ISO 2631-1 clause 6.3.1, ISO 8041).

**Daily exposure (Directive 2002/44/EC, Annex B).** Per seat-surface axis,
``A_i(8) = k_i a_wi sqrt(T / T0)`` with ``T0 = 8 h`` and the directive's multipliers
``k = 1.4, 1.4, 1.0`` (x, y, z; the ISO 2631-1 health factors); A(8) is the highest axis. The
VDV route uses the same multipliers on ``VDV_i (T / T_meas)^(1/4)``, the dose of a measurement of
duration ``T_meas`` extrapolated to the daily exposure ``T`` (the fourth-power dose grows as
``T^(1/4)`` for a stationary exposure). Action and limit values: A(8) 0.5 and 1.15 m/s^2, VDV 9.1
and 21 m/s^1.75 (Article 3); "above" means exceeded (Article 5), so a value equal to the action
value is still below it. Without a measured VDV, the estimated VDV of ISO 2631-1,
``eVDV = 1.4 a_w T^(1/4)``, is used and the result says so (for a Gaussian signal the exact factor
is ``3^(1/4) = 1.316``; the standard's 1.4 is conservative).

**Annex B.** The caution zones for the same exposure time come from
:func:`ride_jax.health_caution_zone` (eq. B.1 ``a_w T^(1/2)``, eq. B.2 ``a_w T^(1/4)``, both
0.43-0.86 m/s^2 at 8 h); the value compared is the highest ``k_i a_wi`` (ISO 2631-1 clause 7.2:
the highest axis on the seat pan, with the health multipliers). ISO 2631-1 bases the zone mainly
on exposures of 4-8 h and draws it from 10 min to 24 h; outside 10 min-24 h the zones are
``None``.

**Motion sickness (ISO 2631-1 clause 9, Annex D).** ``MSDV_z = (int a_wf^2 dt)^(1/2)``
(m/s^1.5) of the vertical acceleration weighted with Wf (0.08-0.63 Hz); for a stationary exposure
``MSDV = a_wf T^(1/2)``. Annex D estimates the percentage of people who may vomit as
``K_m MSDV_z`` with ``K_m = 1/3`` for a mixed population of unadapted male and female adults; the
estimate is clipped at 100 %. Wf lives below the 0.5 Hz where the health and comfort weightings
start, so a frequency-domain a_wf needs a ride response down to about 0.05 Hz:
:func:`ride_jax.stationary_rms` with ``weightings="Wf"`` integrates over the road band
``n_min v``-``n_max v`` (0.22-222 Hz at 80 km/h with the default 0.01-10 cycles/m), outside which
the ISO 8608 road model has no power. For the paper car on class C at 80 km/h its 172-node grid
gives a_wf = 0.0627 m/s^2, within 0.01 % of a dense 200 001-point integral of the same band; the
0.044-0.22 Hz part of the Wf band that this road leaves out adds 3.8 % (``n_min = 0.002``), so lower
``n_min`` when motion sickness matters. A time-domain a_wf needs a record of several minutes (the
Wf poles decay in about 4 s, and the band's longest period is 12 s).

**Exponential running r.m.s.** ``a_w(t0) = [1/tau int_{-inf}^{t0} a_w^2(t) exp((t - t0)/tau)
dt]^(1/2)``, the signal being zero before its first sample. The mean square obeys
``tau dy/dt = a_w^2 - y`` and is integrated exactly for ``a_w^2`` linear between samples (a
first-order-hold recursion), so a sine's steady mean square is exact and the ripple error is about
``(2 pi f dt)^2 / 12`` of the ripple. The maximum is the MTVV with exponential averaging, beside the
linear-window MTVV of :func:`ride_jax.mtvv`.

The signal functions (the exponential running r.m.s. and its MTVV, the MSDV of a signal) run the
jnp kernels of :mod:`ride_jax._comfort.metrics` and work under ``jax.jit``, ``jax.vmap`` and
``jax.grad`` of the signal (``dt`` and ``tau`` static); the exposure formulas are plain arithmetic
on their value arguments (a_w, VDV, MSDV), so those may be traced too. Concrete values are
validated at the boundary; the assessments (:func:`exposure_assessment`) are reports of concrete
numbers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import check_rule, is_concrete
from .metrics import (
    aw_kernel,
    comfort_metrics,
    health_assessment,
    health_caution_zone,
    signal_metric,
    weighted_rms,
)
from .weighting import check_signal, weight_signal

__all__ = [
    "AXIS_FACTORS",
    "EU_A8_ACTION",
    "EU_A8_LIMIT",
    "EU_VDV_ACTION",
    "EU_VDV_LIMIT",
    "EVDV_FACTOR",
    "K_M_MIXED_POPULATION",
    "ExposureAssessment",
    "daily_exposure",
    "daily_vdv",
    "estimated_vdv",
    "exponential_mtvv",
    "exponential_running_rms",
    "exposure_assessment",
    "exposure_time_to_reach",
    "illness_percentage",
    "motion_sickness_dose",
    "motion_sickness_dose_stationary",
    "signal_exposure_assessment",
    "vdv_exposure_time_to_reach",
]

# Directive 2002/44/EC, Article 3(2): whole-body vibration.
EU_A8_ACTION = 0.5  # m/s^2
EU_A8_LIMIT = 1.15  # m/s^2
EU_VDV_ACTION = 9.1  # m/s^1.75
EU_VDV_LIMIT = 21.0  # m/s^1.75
# Directive 2002/44/EC Annex B (= ISO 2631-1 clause 7.2 health factors), seat-surface axes.
AXIS_FACTORS: dict[str, float] = {"x": 1.4, "y": 1.4, "z": 1.0}
REFERENCE_H = 8.0  # T0, h
# ISO 2631-1 estimated VDV (eVDV) = 1.4 a_w T^(1/4).
EVDV_FACTOR = 1.4
# ISO 2631-1 Annex D: percentage who may vomit = K_m MSDV_z, mixed unadapted adult population.
K_M_MIXED_POPULATION = 1.0 / 3.0
# Weightings of the seat-surface axes (ISO 2631-1 clause 7.2 / 8.2) and of motion sickness (9.2).
AXIS_WEIGHTINGS = {"x": "Wd", "y": "Wd", "z": "Wk"}
MOTION_SICKNESS_WEIGHTING = "Wf"
# Annex B caution zones are drawn for 10 min to 24 h (ISO 2631-1 Figure B.1).
_ANNEX_B_RANGE_H = (1.0 / 6.0, 24.0)


# --- argument checks ---------------------------------------------------------------------------


def _number(name: str, value, unit: str, *, positive: bool):
    """A concrete value checked finite and >= 0 (or > 0), as a float array; a traced value as it
    is (ValueError naming ``name`` otherwise)."""
    check_rule(name, value, "pos" if positive else "nonneg", unit)
    return np.asarray(value, dtype=float) if is_concrete(value) else value


def _exposure_hours(exposure_h) -> float:
    t = float(_number("exposure_h", exposure_h, "h", positive=True))
    if t > 24.0:
        raise ValueError(f"exposure_h must be a daily exposure within (0, 24] h, got {t!r}")
    return t


def _axis(axis: str) -> float:
    if axis not in AXIS_FACTORS:
        raise ValueError(f"axis must be one of x, y, z, got {axis!r}")
    return AXIS_FACTORS[axis]


def _tau(tau, dt) -> float:
    t = float(_number("tau", tau, "s", positive=True))
    if t < float(dt):
        raise ValueError(f"tau must be >= dt = {float(dt)!r} s, got {t!r}")
    return t


# --- daily exposure (Directive 2002/44/EC) -----------------------------------------------------


def daily_exposure(aw, exposure_h, *, axis: str = "z") -> np.ndarray:
    """Daily exposure ``A(8) = k a_w sqrt(T / 8 h)`` of one axis (Directive 2002/44/EC Annex B).

    Arguments:
        aw: weighted r.m.s. acceleration over the exposure, m/s^2 (>= 0; x, y Wd-weighted, z
            Wk-weighted), any shape.
        exposure_h: daily exposure time T, h (0-24).
        axis: ``"x"``, ``"y"`` (k = 1.4) or ``"z"`` (k = 1).

    Returns:
        A(8), m/s^2, the shape of ``aw``.

    Raises:
        ValueError: for a negative or non-finite ``aw``, an exposure outside (0, 24] h or an
            unknown axis.
    """
    k = _axis(axis)
    a = _number("aw", aw, "m/s^2", positive=False)
    return k * a * math.sqrt(_exposure_hours(exposure_h) / REFERENCE_H)


def daily_vdv(vdv_measured, measured_s, exposure_h, *, axis: str = "z") -> np.ndarray:
    """Daily vibration dose ``k VDV (T / T_meas)^(1/4)`` of one axis, m/s^1.75.

    Arguments:
        vdv_measured: VDV of a measurement, m/s^1.75 (>= 0), any shape.
        measured_s: duration of that measurement, s (> 0).
        exposure_h: daily exposure time T, h (0-24).
        axis: ``"x"``, ``"y"`` (k = 1.4) or ``"z"`` (k = 1).

    Returns:
        the daily VDV with the directive's multiplier, the shape of ``vdv_measured``.

    Raises:
        ValueError: for a negative or non-finite value, a bad duration or an unknown axis.
    """
    k = _axis(axis)
    v = _number("vdv", vdv_measured, "m/s^1.75", positive=False)
    t_meas = float(_number("measured_s", measured_s, "s", positive=True))
    return k * v * (_exposure_hours(exposure_h) * 3600.0 / t_meas) ** 0.25


def estimated_vdv(aw, duration_s, *, factor: float = EVDV_FACTOR) -> np.ndarray:
    """Estimated vibration dose value ``factor a_w T^(1/4)`` (ISO 2631-1 eVDV), m/s^1.75.

    Arguments:
        aw: weighted r.m.s. acceleration, m/s^2 (>= 0), any shape.
        duration_s: exposure duration T, s (> 0).
        factor: 1.4 in ISO 2631-1; ``3 ** 0.25`` is exact for a Gaussian signal.

    Returns:
        eVDV, m/s^1.75, the shape of ``aw``.

    Raises:
        ValueError: for a negative or non-finite value.
    """
    a = _number("aw", aw, "m/s^2", positive=False)
    t = float(_number("duration_s", duration_s, "s", positive=True))
    f = float(_number("factor", factor, "", positive=True))
    return f * a * t**0.25


def exposure_time_to_reach(aw, a8=EU_A8_ACTION, *, axis: str = "z") -> np.ndarray:
    """Daily exposure time at which a constant a_w reaches an A(8) value, h.

    ``T = 8 h (A(8) / (k a_w))^2`` (inverse of :func:`daily_exposure`); ``inf`` for ``a_w = 0``.
    The result may exceed 24 h: the value is then not reached in a day.

    Arguments:
        aw: weighted r.m.s. acceleration, m/s^2 (>= 0), any shape.
        a8: the A(8) to reach, m/s^2 (> 0); default the action value 0.5 (limit: 1.15).
        axis: ``"x"``, ``"y"`` (k = 1.4) or ``"z"`` (k = 1).

    Returns:
        hours, the shape of ``aw``.

    Raises:
        ValueError: for a negative or non-finite value or an unknown axis.
    """
    k = _axis(axis)
    a = _number("aw", aw, "m/s^2", positive=False)
    return _time_to_reach(REFERENCE_H, _number("a8", a8, "m/s^2", positive=True), k * a, 2)


def _time_to_reach(scale_h: float, target, value, power: int):
    """``scale_h (target / value)^power``, h: ``inf`` where ``value`` is 0."""
    with np.errstate(divide="ignore"):
        return scale_h * (float(target) / value) ** power


def vdv_exposure_time_to_reach(
    vdv_measured, measured_s, vdv_target=EU_VDV_ACTION, *, axis: str = "z"
) -> np.ndarray:
    """Daily exposure time at which a stationary exposure reaches a daily VDV, h.

    ``T = T_meas (VDV_target / (k VDV))^4`` (inverse of :func:`daily_vdv`); ``inf`` for a zero
    VDV.

    Arguments:
        vdv_measured: VDV of a measurement, m/s^1.75 (>= 0), any shape.
        measured_s: duration of that measurement, s (> 0).
        vdv_target: daily VDV to reach, m/s^1.75 (> 0); default the action value 9.1 (limit: 21).
        axis: ``"x"``, ``"y"`` (k = 1.4) or ``"z"`` (k = 1).

    Returns hours, the shape of ``vdv_measured``; errors as :func:`exposure_time_to_reach`.
    """
    k = _axis(axis)
    v = _number("vdv", vdv_measured, "m/s^1.75", positive=False)
    t_meas = float(_number("measured_s", measured_s, "s", positive=True))
    target = _number("vdv_target", vdv_target, "m/s^1.75", positive=True)
    return _time_to_reach(t_meas / 3600.0, target, k * v, 4)


def _verdict(value: float, action: float, limit: float) -> str:
    if value > limit:
        return "above limit value"
    return "above action value" if value > action else "below action value"


# --- exponential running r.m.s. (ISO 2631-1 clause 6.3.1, ISO 8041) ----------------------------


def _hold_coefficients(h: float) -> tuple[float, float, float]:
    """``(alpha, c_new, c_old)`` of ``y_k = alpha y_{k-1} + c_new u_k + c_old u_{k-1}``: the exact
    solution of ``tau y' = u - y`` over one step ``h = dt / tau`` with ``u`` linear in between."""
    alpha = math.exp(-h)
    if h < 1e-4:  # the closed forms below lose ~eps/h to cancellation; the series is exact here
        return alpha, h / 2 - h**2 / 6 + h**3 / 24, h / 2 - h**2 / 3 + h**3 / 8
    c_new = (h + math.expm1(-h)) / h
    return alpha, c_new, -math.expm1(-h) - c_new


def exponential_kernel(a, dt: float, tau: float) -> jax.Array:
    """Exponential running r.m.s. of a weighted signal (time constant ``tau`` s, static).

    The mean square obeys ``y_k = exp(-h) y_{k-1} + c_new u_k + c_old u_{k-1}`` (``u = a^2``,
    ``h = dt / tau``, ``y_0 = 0``: nothing integrated yet), run as a ``lax.scan`` over time: a
    sum of positive terms decaying by ``exp(-h)`` per step (no growing factor to overflow). A scan
    compiles in a fifth of an associative scan's time (0.25 against 1.4 s for 20 000 samples) and
    runs as fast (0.3 ms).
    """
    alpha, c_new, c_old = _hold_coefficients(dt / tau)
    u = jnp.moveaxis(a**2, -1, 0)
    v = jnp.concatenate([jnp.zeros_like(u[:1]), c_new * u[1:] + c_old * u[:-1]], axis=0)

    def step(y, v_k):
        y = alpha * y + v_k
        return y, y

    _, y = jax.lax.scan(step, jnp.zeros_like(v[0]), v)
    return jnp.sqrt(jnp.maximum(jnp.moveaxis(y, 0, -1), 0.0))


def exponential_mtvv_kernel(a, dt: float, tau: float) -> jax.Array:
    """The largest exponential running r.m.s."""
    return jnp.max(exponential_kernel(a, dt, tau), axis=-1)


def msdv_kernel(a, dt: float, _) -> jax.Array:
    """MSDV ``(sum a^2 dt)^(1/2)``, as ``a_w T^(1/2)``."""
    return aw_kernel(a, dt, 0) * math.sqrt(a.shape[-1] * dt)


def exponential_running_rms(
    signal, dt: float, *, tau: float = 1.0, weighting: str | None = "Wk"
) -> jax.Array:
    """Running r.m.s. with exponential averaging (ISO 2631-1 clause 6.3.1, ISO 8041), m/s^2.

    ``a_w(t0) = [1/tau int_{-inf}^{t0} a_w^2(t) exp((t - t0)/tau) dt]^(1/2)``, the signal being
    zero before its first sample (so the first value is 0); exact for ``a_w^2`` linear between
    samples (module docstring). Traceable in ``signal``.

    Arguments:
        signal: acceleration samples, m/s^2, time along the last axis.
        dt: sampling interval, s (> 0; concrete, static under ``jax.jit``).
        tau: time constant, s (ISO 2631-1 recommends 1 s; >= dt; concrete).
        weighting: ISO 2631-1 weighting name, or ``None`` if ``signal`` is already weighted.

    Returns:
        the running r.m.s. at every sample, m/s^2, the shape of ``signal``.

    Raises:
        ValueError: dt <= 0, tau < dt, NaN/inf samples, fewer than 2 samples, unknown weighting.
    """
    return signal_metric(exponential_kernel, signal, dt, weighting, static=_tau_of(tau))


def exponential_mtvv(
    signal, dt: float, *, tau: float = 1.0, weighting: str | None = "Wk"
) -> jax.Array:
    """Maximum transient vibration value with exponential averaging: the largest
    :func:`exponential_running_rms`, m/s^2 (leading shape of ``signal``)."""
    return signal_metric(exponential_mtvv_kernel, signal, dt, weighting, static=_tau_of(tau))


def _tau_of(tau):
    """The static argument of the exponential kernels: ``tau`` checked (>= dt), s."""
    return lambda dt, n: _tau(tau, dt)


# --- motion sickness (ISO 2631-1 clause 9, Annex D) ---------------------------------------------


def motion_sickness_dose(signal, dt: float, *, weighting: str | None = "Wf") -> jax.Array:
    """Motion sickness dose value ``MSDV_z = (int a_wf^2 dt)^(1/2)`` of a vertical signal, m/s^1.5.

    Arguments:
        signal: vertical acceleration samples, m/s^2, time along the last axis.
        dt: sampling interval, s (> 0).
        weighting: ``"Wf"`` (ISO 2631-1 clause 9), or ``None`` if ``signal`` is Wf-weighted.

    Returns:
        MSDV over the signal's duration, m/s^1.5, the leading shape of ``signal``.

    Raises:
        ValueError: as :func:`ride_jax.weighted_rms`.
    """
    return signal_metric(msdv_kernel, signal, dt, weighting)


def motion_sickness_dose_stationary(aw_wf, duration_s) -> np.ndarray:
    """MSDV of a stationary exposure, ``a_wf T^(1/2)``, m/s^1.5.

    Arguments:
        aw_wf: Wf-weighted r.m.s. vertical acceleration, m/s^2 (>= 0), any shape (e.g. from
            :func:`ride_jax.stationary_rms` with ``weightings="Wf"``: see the module docstring for
            the band it covers).
        duration_s: exposure (journey) time, s (> 0).

    Returns:
        MSDV, m/s^1.5, the shape of ``aw_wf``.

    Raises:
        ValueError: for a negative or non-finite value.
    """
    a = _number("aw_wf", aw_wf, "m/s^2", positive=False)
    return a * math.sqrt(float(_number("duration_s", duration_s, "s", positive=True)))


def illness_percentage(msdv, *, k_m: float = K_M_MIXED_POPULATION) -> np.ndarray:
    """Percentage of people who may vomit, ``K_m MSDV_z`` (ISO 2631-1 Annex D), clipped at 100.

    Arguments:
        msdv: motion sickness dose value, m/s^1.5 (>= 0), any shape.
        k_m: population constant, % per m/s^1.5; 1/3 for a mixed population of unadapted male
            and female adults (ISO 2631-1 Annex D).

    Returns:
        percentage, the shape of ``msdv``.

    Raises:
        ValueError: for a negative or non-finite value.
    """
    m = _number("msdv", msdv, "m/s^1.5", positive=False)
    k = float(_number("k_m", k_m, "% per m/s^1.5", positive=True))
    return (k * m).clip(max=100.0)  # an array method: numpy's or jax's, traced or not


# --- one assessment -----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ExposureAssessment:
    """Health and motion-sickness exposure of one seat for a stated daily exposure time.

    Per-axis entries are dicts keyed ``"x"``, ``"y"``, ``"z"`` (only the axes given). Times that
    are never reached are ``inf`` (``None`` in :meth:`to_dict`).

    Attributes:
        exposure_h: daily exposure time T, h.
        aw: weighted r.m.s. per axis (x, y Wd; z Wk), m/s^2.
        a8_axes: ``k a_w sqrt(T / 8 h)`` per axis, m/s^2.
        a8: the daily exposure A(8): the highest axis, m/s^2.
        a8_axis: the axis that sets A(8).
        a8_verdict: ``"below action value"``, ``"above action value"`` or ``"above limit value"``
            (0.5 and 1.15 m/s^2).
        time_to_action_h, time_to_limit_h: exposure time at which A(8) reaches 0.5 / 1.15 m/s^2
            (the first axis to get there), h.
        vdv_axes: daily VDV per axis with the directive's multipliers, m/s^1.75.
        vdv: the daily VDV: the highest axis, m/s^1.75.
        vdv_source: ``"measured"`` (VDV of a signal, extrapolated with ``(T / T_meas)^(1/4)``) or
            ``"estimated"`` (ISO 2631-1 eVDV = 1.4 a_w T^(1/4)).
        vdv_verdict: as ``a8_verdict`` against 9.1 and 21 m/s^1.75.
        vdv_time_to_action_h, vdv_time_to_limit_h: exposure time at which the daily VDV reaches
            9.1 / 21 m/s^1.75, h.
        health_aw: the value Annex B compares: the highest ``k a_w``, m/s^2.
        caution_zone_b1, caution_zone_b2: Annex B zone ``(lower, upper)`` at T, m/s^2 (``None``
            outside 10 min-24 h).
        health_b1, health_b2: ``"below"``, ``"caution"`` or ``"above"`` that zone (or ``None``).
        mtvv_linear, mtvv_exponential: MTVV per axis, linear and exponential averaging
            (tau = 1 s), m/s^2; ``None`` without signals.
        aw_wf: Wf-weighted r.m.s. vertical acceleration, m/s^2 (``None`` if not given).
        msdv: motion sickness dose value over T, m/s^1.5 (``None`` without ``aw_wf``).
        illness_percent: ``msdv / 3``, % who may vomit (mixed adult population), clipped at 100.
    """

    exposure_h: float
    aw: dict[str, float]
    a8_axes: dict[str, float]
    a8: float
    a8_axis: str
    a8_verdict: str
    time_to_action_h: float
    time_to_limit_h: float
    vdv_axes: dict[str, float]
    vdv: float
    vdv_source: str
    vdv_verdict: str
    vdv_time_to_action_h: float
    vdv_time_to_limit_h: float
    health_aw: float
    caution_zone_b1: tuple[float, float] | None
    caution_zone_b2: tuple[float, float] | None
    health_b1: str | None
    health_b2: str | None
    mtvv_linear: dict[str, float] | None = None
    mtvv_exponential: dict[str, float] | None = None
    aw_wf: float | None = None
    msdv: float | None = None
    illness_percent: float | None = None

    def to_dict(self) -> dict:
        """Plain JSON-ready values: tuples as lists, ``inf`` as ``None``."""
        return _plain(dataclasses.asdict(self))


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _per_axis(name: str, values, unit: str) -> dict[str, float]:
    if not isinstance(values, Mapping):
        values = {"z": values}
    if not values:
        raise ValueError(f"{name} needs at least one of the axes x, y, z")
    out = {}
    for axis, v in values.items():
        _axis(axis)
        arr = _number(f"{name}[{axis!r}]", v, unit, positive=False)
        if arr.ndim:
            raise ValueError(f"{name}[{axis!r}] must be one number, got shape {arr.shape}")
        out[axis] = float(arr)
    return {a: out[a] for a in AXIS_FACTORS if a in out}


def exposure_assessment(
    aw,
    exposure_h: float,
    *,
    vdv=None,
    measured_s: float | None = None,
    aw_wf: float | None = None,
) -> ExposureAssessment:
    """Daily exposure, Annex B zones and motion sickness for a stated exposure time.

    Arguments:
        aw: weighted r.m.s. seat acceleration per axis, ``{"x": ..., "y": ..., "z": ...}`` m/s^2
            (any non-empty subset; x, y Wd-weighted, z Wk-weighted), or one number for z. Assumed
            to hold over the whole exposure (stationary).
        exposure_h: daily exposure time T, h (0-24).
        vdv: measured VDV per axis (same axes as ``aw``), m/s^1.75, over ``measured_s``;
            ``None`` uses the estimated VDV 1.4 a_w T^(1/4).
        measured_s: duration of the measurement behind ``vdv``, s (required with ``vdv``).
        aw_wf: Wf-weighted r.m.s. vertical acceleration, m/s^2, for the motion sickness dose.

    Returns:
        :class:`ExposureAssessment`.

    Raises:
        ValueError: for a negative or non-finite value, an unknown axis, an exposure outside
            (0, 24] h, ``vdv`` without ``measured_s`` or on other axes than ``aw``.
    """
    t_h = _exposure_hours(exposure_h)
    a = _per_axis("aw", aw, "m/s^2")
    if vdv is None:
        if measured_s is not None:
            raise ValueError("measured_s is the duration behind vdv; give vdv as well")
        # eVDV over the exposure is a VDV "measured" over T itself.
        v_meas = {ax: float(estimated_vdv(v, t_h * 3600.0)) for ax, v in a.items()}
        parts = _vdv_part(v_meas, t_h * 3600.0, t_h, "estimated")
    else:
        if measured_s is None:
            raise ValueError("vdv needs measured_s, the duration of the measurement in s")
        v_meas = _per_axis("vdv", vdv, "m/s^1.75")
        if set(v_meas) != set(a):
            raise ValueError(
                f"vdv must have the axes of aw ({', '.join(a)}), got {', '.join(v_meas)}"
            )
        t_meas = float(_number("measured_s", measured_s, "s", positive=True))
        parts = _vdv_part(v_meas, t_meas, t_h, "measured")
    parts.update(_a8_part(a, t_h), **_annex_b_part(a, t_h))
    if aw_wf is not None:
        aw_wf = float(_number("aw_wf", aw_wf, "m/s^2", positive=False))
        msdv = float(motion_sickness_dose_stationary(aw_wf, t_h * 3600.0))
        parts.update(aw_wf=aw_wf, msdv=msdv, illness_percent=float(illness_percentage(msdv)))
    return ExposureAssessment(exposure_h=t_h, aw=a, **parts)


_A8_KEYS = ("a8_axes", "a8", "a8_axis", "a8_verdict", "time_to_action_h", "time_to_limit_h")
_VDV_KEYS = (
    "vdv_axes",
    "vdv",
    "vdv_axis",
    "vdv_verdict",
    "vdv_time_to_action_h",
    "vdv_time_to_limit_h",
)


def _a8_part(a: dict[str, float], t_h: float) -> dict:
    """The A(8) fields of :class:`ExposureAssessment`."""
    daily = {ax: float(daily_exposure(v, t_h, axis=ax)) for ax, v in a.items()}
    reach = lambda ax, target: exposure_time_to_reach(a[ax], target, axis=ax)  # noqa: E731
    return dict(zip(_A8_KEYS, _against(daily, reach, EU_A8_ACTION, EU_A8_LIMIT), strict=True))


def _vdv_part(v_meas: dict[str, float], t_meas: float, t_h: float, source: str) -> dict:
    """The daily VDV fields of :class:`ExposureAssessment` from per-axis VDVs over ``t_meas`` s."""
    daily = {ax: float(daily_vdv(v, t_meas, t_h, axis=ax)) for ax, v in v_meas.items()}
    reach = lambda ax, target: vdv_exposure_time_to_reach(  # noqa: E731
        v_meas[ax], t_meas, target, axis=ax
    )
    out = dict(zip(_VDV_KEYS, _against(daily, reach, EU_VDV_ACTION, EU_VDV_LIMIT), strict=True))
    del out["vdv_axis"]
    return {**out, "vdv_source": source}


def _against(daily: dict[str, float], reach, action: float, limit: float) -> tuple:
    """``(daily, worst, worst axis, verdict, time to action, time to limit)`` of per-axis daily
    values; ``reach(axis, target)`` is the exposure time at which an axis reaches ``target``."""
    axis = max(daily, key=daily.get)
    times = [min(float(reach(ax, target)) for ax in daily) for target in (action, limit)]
    return daily, daily[axis], axis, _verdict(daily[axis], action, limit), *times


def _annex_b_part(a: dict[str, float], t_h: float) -> dict:
    """The Annex B fields of :class:`ExposureAssessment` (zones ``None`` outside 10 min-24 h)."""
    health_aw = max(AXIS_FACTORS[ax] * v for ax, v in a.items())
    out = {"health_aw": health_aw}
    lo, hi = _ANNEX_B_RANGE_H
    for eq in ("B.1", "B.2"):
        inside = lo - 1e-12 <= t_h <= hi
        key = eq.replace(".", "").lower()  # b1, b2
        out[f"caution_zone_{key}"] = health_caution_zone(t_h, equation=eq) if inside else None
        out[f"health_{key}"] = health_assessment(health_aw, t_h, equation=eq) if inside else None
    return out


def signal_exposure_assessment(
    signals, dt: float, exposure_h: float, *, tau: float = 1.0, keep=None
) -> ExposureAssessment:
    """:func:`exposure_assessment` of measured (or simulated) seat accelerations.

    Each axis is weighted (x, y Wd; z Wk) over its whole history (the filter starting from rest)
    and evaluated on the samples ``keep`` for a_w, the measured VDV and the linear and exponential
    MTVV; the vertical axis is also weighted with Wf for the motion sickness dose. The evaluated
    samples are taken as representative of the whole exposure: VDV scales as
    ``(T / T_meas)^(1/4)``, MSDV as ``(T / T_meas)^(1/2)``.

    Arguments:
        signals: unweighted seat-surface accelerations, ``{"x": (n,), "y": (n,), "z": (n,)}``
            m/s^2 (any non-empty subset of the axes, all of one length), or one (n,) array for z.
        dt: sampling interval, s (> 0).
        exposure_h: daily exposure time T, h (0-24).
        tau: running r.m.s. time (linear window and exponential time constant), s.
        keep: boolean mask (n,) of the samples evaluated (default all), e.g. ``t >= t_start``.

    Returns:
        :class:`ExposureAssessment` with the MTVV fields (and the MSDV when z is given).

    Raises:
        ValueError: as :func:`exposure_assessment` and :func:`ride_jax.weighted_rms`, for signals
            of different lengths or not one-dimensional.
    """
    if not isinstance(signals, Mapping):
        signals = {"z": signals}
    if not signals:
        raise ValueError("signals needs at least one of the axes x, y, z")
    xs = {}
    for axis, s in signals.items():
        _axis(axis)
        x, _ = check_signal(s, dt)
        if x.ndim != 1:
            raise ValueError(f"signals[{axis!r}] must be one signal (n,), got shape {x.shape}")
        xs[axis] = x
    lengths = {x.shape[0] for x in xs.values()}
    if len(lengths) > 1:
        raise ValueError(f"signals must all have the same length, got {sorted(lengths)} samples")
    mask = slice(None) if keep is None else np.asarray(keep, dtype=bool)
    xs = {a: xs[a] for a in AXIS_FACTORS if a in xs}
    weighted = {a: weight_signal(x, dt, AXIS_WEIGHTINGS[a])[mask] for a, x in xs.items()}
    n = next(iter(weighted.values())).shape[0]
    t_tau = _tau(tau, dt)
    # The programs of comfort_metrics and exponential_mtvv (those a report of the same axes
    # has compiled already): a_w, VDV, linear and exponential MTVV of each axis.
    metrics = {a: comfort_metrics(w, dt, weighting=None, tau=t_tau) for a, w in weighted.items()}
    aw, vdvs, lin = ({a: float(getattr(m, k)) for a, m in metrics.items()} for k in _AXIS_KEYS)
    expo = {
        a: float(exponential_mtvv(w, dt, tau=t_tau, weighting=None)) for a, w in weighted.items()
    }
    aw_wf = None
    if "z" in xs:
        wf = weight_signal(xs["z"], dt, MOTION_SICKNESS_WEIGHTING)[mask]
        aw_wf = float(weighted_rms(wf, dt, None))
    result = exposure_assessment(aw, exposure_h, vdv=vdvs, measured_s=n * float(dt), aw_wf=aw_wf)
    return dataclasses.replace(result, mtvv_linear=lin, mtvv_exponential=expo)


_AXIS_KEYS = ("aw", "vdv", "mtvv")
