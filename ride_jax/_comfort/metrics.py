"""ISO 2631-1 (1997) evaluation of whole-body vibration: a_w, running r.m.s. and MTVV, VDV, crest
factor, the clause 6.3 rule, total values, comfort reactions (Annex C), the health guidance caution
zone (Annex B) and the two Griffin bands the paper cites.

Time-domain metrics take a sampled acceleration (m/s^2), weight it with :func:`weight_signal`
(unless told it is already weighted) and evaluate it with numpy: they are reporting tools for
concrete signals, not traced code. The frequency-domain a_w of a design on a random road is
:func:`ride_jax.stationary_rms`.

Comfort bands (Annex C) overlap on purpose; :func:`comfort_band` returns every reaction whose range
holds the value and a single main one, chosen by the nearest band centre on a log scale (the
geometric mean of the band limits). The boundaries between main reactions then fall at the
geometric means of the overlaps: 0.315, 0.561, 0.894, 1.414 and 2.236 m/s^2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .weighting import WEIGHTINGS, check_signal, weight_signal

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


def _as_signal(signal, dt) -> np.ndarray:
    return check_signal(signal, dt)


def _weighted(signal, dt, weighting: str | None) -> np.ndarray:
    x = _as_signal(signal, dt)
    if weighting is None:
        return x
    if weighting not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {weighting!r}; valid: {', '.join(WEIGHTINGS)} or None")
    return weight_signal(x, float(dt), weighting)


def weighted_rms(signal, dt: float, weighting: str | None = "Wk") -> np.ndarray:
    """Frequency-weighted r.m.s. acceleration a_w (ISO 2631-1 eq. 1).

    Arguments:
        signal: acceleration samples, m/s^2, time along the last axis.
        dt: sampling interval, s (> 0).
        weighting: ISO 2631-1 weighting name, or ``None`` if ``signal`` is already weighted.

    Returns:
        a_w, m/s^2, the leading shape of ``signal``.

    Raises:
        ValueError: dt <= 0, NaN/inf samples, fewer than 2 samples, unknown weighting.
    """
    a = _weighted(signal, dt, weighting)
    return np.sqrt(np.mean(a**2, axis=-1))


def running_rms(signal, dt: float, *, tau: float = 1.0, weighting: str | None = "Wk") -> np.ndarray:
    """Running r.m.s. with linear integration over the last ``tau`` seconds (ISO 2631-1 eq. 2).

    Arguments:
        signal, dt, weighting: as :func:`weighted_rms`.
        tau: integration time, s (ISO 2631-1 recommends 1 s).

    Returns:
        running r.m.s., m/s^2, shape ``signal.shape[:-1] + (n - w + 1,)`` with ``w = round(tau /
        dt)`` samples per window: one value per full window, ending at sample ``w - 1 + i``.

    Raises:
        ValueError: as :func:`weighted_rms`, tau <= 0, or a signal shorter than the window.
    """
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be > 0 s and finite, got {tau!r}")
    a = _weighted(signal, dt, weighting)
    w = max(1, int(round(tau / float(dt))))
    if a.shape[-1] < w:
        raise ValueError(
            f"signal of {a.shape[-1]} samples ({a.shape[-1] * float(dt):.3g} s) is shorter than "
            f"the running r.m.s. window tau = {tau} s ({w} samples)"
        )
    c = np.cumsum(np.concatenate([np.zeros((*a.shape[:-1], 1)), a**2], axis=-1), axis=-1)
    return np.sqrt(np.clip((c[..., w:] - c[..., :-w]) / w, 0.0, None))


def mtvv(signal, dt: float, *, tau: float = 1.0, weighting: str | None = "Wk") -> np.ndarray:
    """Maximum transient vibration value: the largest running r.m.s. (m/s^2); see
    :func:`running_rms`."""
    return np.max(running_rms(signal, dt, tau=tau, weighting=weighting), axis=-1)


def vdv(signal, dt: float, weighting: str | None = "Wk") -> np.ndarray:
    """Fourth-power vibration dose value ``(int a_w^4 dt)^(1/4)``, m/s^1.75 (ISO 2631-1 eq. 3).

    Arguments and errors as :func:`weighted_rms`.
    """
    a = _weighted(signal, dt, weighting)
    return (np.sum(a**4, axis=-1) * float(dt)) ** 0.25


def crest_factor(signal, dt: float, weighting: str | None = "Wk") -> np.ndarray:
    """Crest factor: peak |a_w| over the r.m.s. a_w of the weighted signal (dimensionless).

    Arguments and errors as :func:`weighted_rms`.
    """
    a = _weighted(signal, dt, weighting)
    return np.max(np.abs(a), axis=-1) / np.sqrt(np.mean(a**2, axis=-1))


@dataclasses.dataclass(frozen=True)
class ComfortMetrics:
    """ISO 2631-1 evaluation of one weighted acceleration signal.

    Attributes:
        aw: weighted r.m.s., m/s^2.
        mtvv: maximum running r.m.s. (tau = 1 s), m/s^2.
        vdv: vibration dose value, m/s^1.75.
        crest_factor: peak / r.m.s. of the weighted signal.
        duration: signal duration T, s.
        mtvv_ratio: MTVV / a_w (clause 6.3: > 1.5 means a_w underestimates).
        vdv_ratio: VDV / (a_w T^(1/4)) (clause 6.3: > 1.75 means a_w underestimates).
        basic_method_adequate: crest factor <= 9 and both ratios below their limits.
    """

    aw: float
    mtvv: float
    vdv: float
    crest_factor: float
    duration: float
    mtvv_ratio: float
    vdv_ratio: float
    basic_method_adequate: bool

    def to_dict(self) -> dict:
        """Plain Python values."""
        return dataclasses.asdict(self)


def comfort_metrics(
    signal, dt: float, *, weighting: str | None = "Wk", tau: float = 1.0
) -> ComfortMetrics:
    """a_w, MTVV, VDV, crest factor and the clause 6.3 rule for one signal.

    Arguments:
        signal: (n,) acceleration samples, m/s^2 (one signal).
        dt: s (> 0); weighting as :func:`weighted_rms`; tau: running r.m.s. time, s.

    Returns:
        :class:`ComfortMetrics`.

    Raises:
        ValueError: as :func:`running_rms`, or a signal that is not one-dimensional.
    """
    x = _as_signal(signal, dt)
    if x.ndim != 1:
        raise ValueError(f"comfort_metrics takes one signal (n,), got shape {x.shape}")
    a = _weighted(x, dt, weighting)
    dur = a.shape[-1] * float(dt)
    aw = float(weighted_rms(a, dt, None))
    m = float(mtvv(a, dt, tau=tau, weighting=None))
    v = float(vdv(a, dt, None))
    cf = float(crest_factor(a, dt, None))
    mr = m / aw if aw > 0 else 0.0
    vr = v / (aw * dur**0.25) if aw > 0 else 0.0
    ok = cf <= CREST_FACTOR_LIMIT and mr <= MTVV_RATIO_LIMIT and vr <= VDV_RATIO_LIMIT
    return ComfortMetrics(aw, m, v, cf, dur, mr, vr, bool(ok))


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
