"""ISO 2631-1 (1997) evaluation of whole-body vibration: a_w, running r.m.s. and MTVV, VDV, crest
factor, the clause 6.3 rule, total values, comfort reactions (Annex C), the health guidance caution
zone (Annex B) and the two Griffin bands the paper cites.

Time-domain metrics take a sampled acceleration (m/s^2), weight it with :func:`weight_signal`
(unless told it is already weighted) and evaluate it in jnp: each works under ``jax.jit``,
``jax.vmap`` and ``jax.grad`` of the signal and gives the eager value. The step ``dt``, the
weighting name and the running r.m.s. time ``tau`` are static (concrete Python values: they set
array lengths); a concrete signal is validated at the boundary (NaN, infinity, too few samples)
before anything is traced. The frequency-domain a_w of a design on a random road is
:func:`ride_jax.stationary_rms`.

Comfort bands (Annex C) overlap on purpose; :func:`comfort_band` returns every reaction whose range
holds the value and a single main one, chosen by the nearest band centre on a log scale (the
geometric mean of the band limits). The boundaries between main reactions then fall at the
geometric means of the overlaps: 0.315, 0.561, 0.894, 1.414 and 2.236 m/s^2.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import is_concrete
from .weighting import apply_weighting, check_signal, check_weighting, weight_signal

__all__ = [
    "ANNEX_C_BANDS",
    "MAIN_BAND_EDGES",
    "GRIFFIN_24H_BAND",
    "GRIFFIN_AMPLIFYING_SEAT_HZ",
    "ComfortBand",
    "ComfortMetrics",
    "comfort_band",
    "comfort_metrics",
    "crest_factor",
    "griffin_assessment",
    "health_caution_zone",
    "health_assessment",
    "mtvv",
    "running_rms",
    "signal_metric",
    "signal_report",
    "total_value",
    "vdv",
    "weighted_rms",
]

# ISO 2631-1 Annex C, m/s^2 (lower, upper); the bands overlap on purpose.
ANNEX_C_BANDS: tuple[tuple[str, float, float], ...] = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)
# Main-reaction boundaries: geometric means of the overlaps (see the module docstring). Band i of
# ANNEX_C_BANDS is the main reaction on [MAIN_BAND_EDGES[i - 1], MAIN_BAND_EDGES[i]).
MAIN_BAND_EDGES = (
    0.315,
    math.sqrt(0.5 * 0.63),
    math.sqrt(0.8 * 1.0),
    math.sqrt(1.25 * 1.6),
    math.sqrt(2.0 * 2.5),
)

# Griffin (2009) as cited by the paper: seat a_w of 0.1-0.45 m/s^2 does not harm health over a
# 24 h exposure; seat natural frequencies of 0.5-4 Hz amplify the input (discomfort).
GRIFFIN_24H_BAND = (0.1, 0.45)  # m/s^2
GRIFFIN_AMPLIFYING_SEAT_HZ = (0.5, 4.0)  # Hz

# ISO 2631-1 clause 6.3: thresholds above which the basic (a_w) method may underestimate.
CREST_FACTOR_LIMIT = 9.0
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75

# Total value k factors (clause 8.2 comfort on the seat surface, 7.2 health): x, y, z.
K_FACTORS = {"comfort": (1.0, 1.0, 1.0), "health": (1.4, 1.4, 1.0)}

# Annex B health guidance caution zone at 8 h (eq. B.1 a_w T^1/2 = const), m/s^2.
_CAUTION_8H = (0.43, 0.86)


def _checked(signal, dt, weighting: str | None):
    """The validated signal and ``dt`` as a float (boundary checks, before any tracing)."""
    check_weighting(weighting)
    return check_signal(signal, dt)


def _weight(x, dt: float, weighting: str | None) -> jax.Array:
    return jnp.asarray(x) if weighting is None else apply_weighting(x, dt, weighting)


def window_samples(tau, dt: float, n: int) -> int:
    """Samples in a running r.m.s. window of ``tau`` s (concrete), checked against ``n``."""
    if not is_concrete(tau):
        raise ValueError("tau must be a concrete number > 0 s (static under jax.jit)")
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be > 0 s and finite, got {tau!r}")
    w = max(1, int(round(tau / dt)))
    if n < w:
        raise ValueError(
            f"signal of {n} samples ({n * dt:.3g} s) is shorter than the running r.m.s. window "
            f"tau = {tau} s ({w} samples)"
        )
    return w


def _rms(a) -> jax.Array:
    return jnp.sqrt(jnp.mean(a**2, axis=-1))


def _running_mean_square(a, w: int) -> jax.Array:
    """Mean square over each full window of ``w`` samples.

    Each window is summed on its own (``lax.reduce_window``, n w additions): no difference of
    cumulative sums to cancel, and it compiles in a third of a cumulative sum's time on XLA:CPU
    (0.18 against 0.47 s for 20 000 samples; it runs in 5 ms with w = 1000).
    """
    ones = (1,) * a.ndim
    total = jax.lax.reduce_window(a**2, 0.0, jax.lax.add, ones[:-1] + (w,), ones, "VALID")
    return total / w


# Kernels ``(weighted signal, dt, window samples) -> value``: each formula once.
def aw_kernel(a, dt: float, w: int) -> jax.Array:
    """a_w: the r.m.s. of the weighted signal (ISO 2631-1 eq. 1)."""
    return _rms(a)


def vdv_kernel(a, dt: float, w: int) -> jax.Array:
    """VDV: ``(sum a^4 dt)^(1/4)`` (ISO 2631-1 eq. 3)."""
    return (jnp.sum(a**4, axis=-1) * dt) ** 0.25


def running_rms_kernel(a, dt: float, w: int) -> jax.Array:
    """Running r.m.s. over full windows of ``w`` samples (ISO 2631-1 eq. 2)."""
    return jnp.sqrt(_running_mean_square(a, w))


def mtvv_kernel(a, dt: float, w: int) -> jax.Array:
    """MTVV: the root of the largest windowed mean square (the same value as the largest running
    r.m.s.; ``jax.grad`` then never meets the root of a silent window)."""
    return jnp.sqrt(jnp.max(_running_mean_square(a, w), axis=-1))


def crest_kernel(a, dt: float, w: int) -> jax.Array:
    """Crest factor: peak |a| over the r.m.s."""
    return jnp.max(jnp.abs(a), axis=-1) / _rms(a)


@functools.partial(jax.jit, static_argnames=("kernel", "dt", "weighting", "w"))
def _program(x, kernel, dt: float, weighting: str | None, w: int):
    return kernel(_weight(x, dt, weighting), dt, w)


def signal_metric(kernel, signal, dt, weighting: str | None, *, static=None, one_signal=False):
    """Validate at the boundary, then run ``kernel`` on the weighted signal as one jitted program.

    Arguments:
        kernel: a module-level function ``(a, dt, w) -> value`` (static: it keys the program).
        signal: samples, time along the last axis (concrete or traced).
        dt: s (concrete). weighting: name or ``None``.
        static: ``(dt, n) -> w``, the kernel's static argument from the validated step and the
            signal's length (it validates its own input); ``None`` for ``w = 0``.
        one_signal: require a single (n,) signal.
    """
    x, dt = _checked(signal, dt, weighting)
    if one_signal and jnp.ndim(x) != 1:
        raise ValueError(f"comfort_metrics takes one signal (n,), got shape {jnp.shape(x)}")
    w = 0 if static is None else static(dt, jnp.shape(x)[-1])
    return _program(x, kernel=kernel, dt=dt, weighting=weighting, w=w)


def _window_of(tau):
    """The static argument of the running r.m.s. kernels: samples per ``tau`` s window."""
    return lambda dt, n: window_samples(tau, dt, n)


def weighted_rms(signal, dt: float, weighting: str | None = "Wk") -> jax.Array:
    """Frequency-weighted r.m.s. acceleration a_w (ISO 2631-1 eq. 1).

    Arguments:
        signal: acceleration samples, m/s^2, time along the last axis (traceable).
        dt: sampling interval, s (> 0; concrete, static under ``jax.jit``).
        weighting: ISO 2631-1 weighting name, or ``None`` if ``signal`` is already weighted.

    Returns:
        a_w, m/s^2, the leading shape of ``signal``.

    Raises:
        ValueError: dt traced or <= 0, NaN/inf samples, fewer than 2 samples, unknown weighting.
    """
    return signal_metric(aw_kernel, signal, dt, weighting)


def running_rms(signal, dt: float, *, tau: float = 1.0, weighting: str | None = "Wk") -> jax.Array:
    """Running r.m.s. with linear integration over the last ``tau`` seconds (ISO 2631-1 eq. 2).

    Arguments:
        signal, dt, weighting: as :func:`weighted_rms`.
        tau: integration time, s (ISO 2631-1 recommends 1 s; concrete, static under jit).

    Returns:
        running r.m.s., m/s^2, shape ``signal.shape[:-1] + (n - w + 1,)`` with ``w = round(tau /
        dt)`` samples per window: one value per full window, ending at sample ``w - 1 + i``.

    Raises:
        ValueError: as :func:`weighted_rms`, tau <= 0, or a signal shorter than the window.
    """
    return signal_metric(running_rms_kernel, signal, dt, weighting, static=_window_of(tau))


def mtvv(signal, dt: float, *, tau: float = 1.0, weighting: str | None = "Wk") -> jax.Array:
    """Maximum transient vibration value: the largest running r.m.s. (m/s^2); see
    :func:`running_rms`."""
    return signal_metric(mtvv_kernel, signal, dt, weighting, static=_window_of(tau))


def vdv(signal, dt: float, weighting: str | None = "Wk") -> jax.Array:
    """Fourth-power vibration dose value ``(int a_w^4 dt)^(1/4)``, m/s^1.75 (ISO 2631-1 eq. 3).

    Arguments and errors as :func:`weighted_rms`.
    """
    return signal_metric(vdv_kernel, signal, dt, weighting)


def crest_factor(signal, dt: float, weighting: str | None = "Wk") -> jax.Array:
    """Crest factor: peak |a_w| over the r.m.s. a_w of the weighted signal (dimensionless).

    Arguments and errors as :func:`weighted_rms`.
    """
    return signal_metric(crest_kernel, signal, dt, weighting)


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=[
        "aw",
        "mtvv",
        "vdv",
        "crest_factor",
        "mtvv_ratio",
        "vdv_ratio",
        "basic_method_adequate",
    ],
    meta_fields=["duration"],
)
@dataclasses.dataclass(frozen=True)
class ComfortMetrics:
    """ISO 2631-1 evaluation of one weighted acceleration signal (a PyTree: under ``jax.vmap``
    each entry but ``duration`` has the batch's shape).

    Attributes:
        aw: weighted r.m.s., m/s^2.
        mtvv: maximum running r.m.s. (tau = 1 s), m/s^2.
        vdv: vibration dose value, m/s^1.75.
        crest_factor: peak / r.m.s. of the weighted signal.
        duration: signal duration T, s (a Python float: static).
        mtvv_ratio: MTVV / a_w (clause 6.3: > 1.5 means a_w underestimates).
        vdv_ratio: VDV / (a_w T^(1/4)) (clause 6.3: > 1.75 means a_w underestimates).
        basic_method_adequate: crest factor <= 9 and both ratios below their limits.
    """

    aw: jax.Array
    mtvv: jax.Array
    vdv: jax.Array
    crest_factor: jax.Array
    duration: float
    mtvv_ratio: jax.Array
    vdv_ratio: jax.Array
    basic_method_adequate: jax.Array

    def to_dict(self) -> dict:
        """Plain Python values (floats and a bool; nested lists for a batch)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


def _plain(value):
    return value if isinstance(value, float) else np.asarray(value).tolist()


def comfort_metrics(
    signal, dt: float, *, weighting: str | None = "Wk", tau: float = 1.0
) -> ComfortMetrics:
    """a_w, MTVV, VDV, crest factor and the clause 6.3 rule for one signal.

    Arguments:
        signal: (n,) acceleration samples, m/s^2 (one signal; ``jax.vmap`` for a batch).
        dt: s (> 0, static); weighting as :func:`weighted_rms`; tau: running r.m.s. time, s.

    Returns:
        :class:`ComfortMetrics`.

    Raises:
        ValueError: as :func:`running_rms`, or a signal that is not one-dimensional.
    """
    static = _window_of(tau)
    return signal_metric(comfort_kernel, signal, dt, weighting, static=static, one_signal=True)


def comfort_kernel(a, dt: float, w: int) -> ComfortMetrics:
    """:class:`ComfortMetrics` of one weighted signal (window ``w`` samples)."""
    dur = a.shape[-1] * dt
    aw, m, v = aw_kernel(a, dt, w), mtvv_kernel(a, dt, w), vdv_kernel(a, dt, w)
    cf = crest_kernel(a, dt, w)
    positive = aw > 0
    safe = jnp.where(positive, aw, 1.0)  # a silent signal: ratios 0, finite gradients
    mr = jnp.where(positive, m / safe, 0.0)
    vr = jnp.where(positive, v / (safe * dur**0.25), 0.0)
    ok = (cf <= CREST_FACTOR_LIMIT) & (mr <= MTVV_RATIO_LIMIT) & (vr <= VDV_RATIO_LIMIT)
    return ComfortMetrics(aw, m, v, cf, dur, mr, vr, ok)


def signal_report(signal, dt: float, weighting: str, keep=None) -> dict:
    """:func:`comfort_metrics` of one concrete signal as plain values, without ``duration``:
    weighted over its whole history (the filter starting from rest) and evaluated on the samples
    ``keep`` (boolean mask (n,), default all), as the command line reports a simulation.

    Raises:
        ValueError: as :func:`comfort_metrics`.
    """
    a = weight_signal(signal, dt, weighting)
    if keep is not None:
        a = a[np.asarray(keep, dtype=bool)]
    metrics = comfort_metrics(a, dt, weighting=None).to_dict()
    metrics.pop("duration")
    return metrics


def total_value(a_x, a_y, a_z, *, kind: str = "comfort") -> np.ndarray:
    """Vibration total value ``sqrt(k_x^2 a_x^2 + k_y^2 a_y^2 + k_z^2 a_z^2)`` (clause 6.5).

    Arguments:
        a_x, a_y, a_z: weighted r.m.s. along the seat-surface axes, m/s^2 (a_x, a_y Wd-weighted,
            a_z Wk-weighted).
        kind: ``"comfort"`` (k = 1, 1, 1) or ``"health"`` (k = 1.4, 1.4, 1).

    Returns:
        a_v, m/s^2.

    Raises:
        ValueError: for another kind or a negative or non-finite value.
    """
    if kind not in K_FACTORS:
        raise ValueError(f"kind must be comfort or health, got {kind!r}")
    values = [np.asarray(a, dtype=float) for a in (a_x, a_y, a_z)]
    for name, a in zip(("a_x", "a_y", "a_z"), values, strict=True):
        if not np.all(np.isfinite(a) & (a >= 0)):
            raise ValueError(f"{name} must be >= 0 m/s^2 and finite, got {a!r}")
    k = K_FACTORS[kind]
    return np.sqrt(sum((ki * a) ** 2 for ki, a in zip(k, values, strict=True)))


@dataclasses.dataclass(frozen=True)
class ComfortBand:
    """Annex C reaction to a weighted acceleration.

    Attributes:
        main: the single main reaction (nearest band centre on a log scale).
        all: every reaction whose range holds the value, mildest first.
        aw: the value, m/s^2.
    """

    main: str
    all: tuple[str, ...]
    aw: float


def comfort_band(aw: float) -> ComfortBand:
    """ISO 2631-1 Annex C comfort reactions to a weighted r.m.s. acceleration.

    Arguments:
        aw: weighted r.m.s. (or total value) acceleration, m/s^2, finite and >= 0.

    Returns:
        :class:`ComfortBand` (every reaction that applies, and the main one).

    Raises:
        ValueError: for a negative or non-finite value.
    """
    try:
        a = float(aw)
    except (TypeError, ValueError):
        raise ValueError(f"aw must be a number >= 0 m/s^2, got {aw!r}") from None
    if not (math.isfinite(a) and a >= 0):
        raise ValueError(f"aw must be >= 0 m/s^2 and finite, got {aw!r}")
    hits = tuple(
        name
        for i, (name, lo, hi) in enumerate(ANNEX_C_BANDS)
        if (lo <= a < hi) or (i == 0 and a < hi)
    )
    main = ANNEX_C_BANDS[sum(a >= edge for edge in MAIN_BAND_EDGES)][0]
    return ComfortBand(main=main, all=hits, aw=a)


def health_caution_zone(exposure_h: float, *, equation: str = "B.1") -> tuple[float, float]:
    """Lower and upper limits of the Annex B health guidance caution zone, m/s^2.

    Eq. B.1 keeps ``a_w T^(1/2)`` constant, eq. B.2 ``a_w T^(1/4)``; both pass through
    0.43-0.86 m/s^2 at 8 h. ISO 2631-1 draws the zone for exposures of 10 min to 24 h.

    Arguments:
        exposure_h: daily exposure time, h (1/6-24).
        equation: ``"B.1"`` or ``"B.2"``.

    Returns:
        ``(lower, upper)`` m/s^2.

    Raises:
        ValueError: for an exposure outside 1/6-24 h or another equation.
    """
    if equation not in ("B.1", "B.2"):
        raise ValueError(f"equation must be B.1 or B.2, got {equation!r}")
    try:
        t = float(exposure_h)
    except (TypeError, ValueError):
        raise ValueError(f"exposure_h must be a number of hours, got {exposure_h!r}") from None
    if not (math.isfinite(t) and 1 / 6 - 1e-12 <= t <= 24):
        raise ValueError(f"exposure_h must be within 1/6-24 h (10 min to 24 h), got {exposure_h!r}")
    power = 0.5 if equation == "B.1" else 0.25
    scale = (8.0 / t) ** power
    return _CAUTION_8H[0] * scale, _CAUTION_8H[1] * scale


def health_assessment(aw: float, exposure_h: float, *, equation: str = "B.1") -> str:
    """``"below"``, ``"caution"`` or ``"above"`` the Annex B caution zone for an exposure time.

    Arguments and errors as :func:`health_caution_zone`; ``aw`` in m/s^2 (>= 0).
    """
    a = comfort_band(aw).aw  # validates
    lo, hi = health_caution_zone(exposure_h, equation=equation)
    return "below" if a < lo else ("caution" if a <= hi else "above")


def griffin_assessment(seat_aw: float, seat_frequency_hz: float | None = None) -> dict:
    """The two Griffin bands the paper cites.

    Arguments:
        seat_aw: seat weighted r.m.s. acceleration, m/s^2.
        seat_frequency_hz: seat natural frequency, Hz (optional).

    Returns:
        ``{"within_24h_band": bool (seat_aw <= 0.45 m/s^2: acceptable for 24 h),
        "seat_frequency_amplifies": bool or None (0.5-4 Hz)}``.
    """
    a = comfort_band(seat_aw).aw
    out = {"within_24h_band": a <= GRIFFIN_24H_BAND[1], "seat_frequency_amplifies": None}
    if seat_frequency_hz is not None:
        f = float(seat_frequency_hz)
        if not (math.isfinite(f) and f > 0):
            raise ValueError(f"seat_frequency_hz must be > 0 Hz and finite, got {f!r}")
        lo, hi = GRIFFIN_AMPLIFYING_SEAT_HZ
        out["seat_frequency_amplifies"] = lo <= f <= hi
    return out
