"""Measured longitudinal profiles: conditioning, spatial PSD and the ISO 8608 class estimate.

A profile is heights ``z`` (N,) or (N, k) at distances ``x`` (N,) (a CSV or NPZ file read by
:func:`ride_jax.load_profile`). For analysis it is resampled to equal spacing (linear
interpolation), optionally detrended (a least-squares line removed per track) and high-passed
(zero-phase: the spectrum multiplied by the squared-magnitude response of a Butterworth high-pass
of the given cut-off wavelength, ``|H|^2 = 1 / (1 + (n_c / n)^(2 order))``, as profilers remove
grade and long undulations).

The spatial PSD is Welch's estimate in space (Hann window, 50 % overlap, one-sided, m^3 per
cycle/m; the same convention as ``scipy.signal.welch`` with ``fs = 1 / dx``). The ISO 8608 class
estimate fits ``log G_d = log G_d(n0) - w log(n / n0)`` by least squares to the PSD averaged in
octave bands (equal weight per octave, so the many short-wave lines do not dominate) within the
fitted band, and also ``G_d(n0)`` with ``w = 2`` fixed, as ISO 8608 classifies; the class is the one
whose range (geometric mean /2 .. x2, :data:`ride_jax.ISO8608_CLASSES`) holds the ``w = 2`` fit.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from .roads import ISO8608_CLASSES, N0

__all__ = [
    "resample_profile",
    "condition_profile",
    "profile_psd",
    "road_class",
    "check_profile_sampling",
    "MAX_PROFILE_SAMPLES",
]

# A resampled profile of more points than this is refused before it is allocated: 2^24 (16.8
# million, 270 MB for two tracks) is a 840 km profile at 5 cm, or 17 km at 1 mm.
MAX_PROFILE_SAMPLES = 2**24


def resample_profile(x, z, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """Heights at equally spaced distances ``x[0] + i dx`` (linear interpolation).

    Arguments:
        x: (N,) increasing distances, m.
        z: (N,) or (N, k) heights, m.
        dx: spacing, m (> 0).

    Returns:
        ``(x_new, z_new)``.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    if not (math.isfinite(dx) and dx > 0):
        raise ValueError(f"dx must be > 0 m, got {dx!r}")
    count = _sample_count(float(x[-1] - x[0]), dx)
    if count > MAX_PROFILE_SAMPLES:
        raise ValueError(
            f"dx = {dx:.4g} m gives {count:.4g} samples over {x[-1] - x[0]:.6g} m, over the "
            f"{MAX_PROFILE_SAMPLES} allowed"
        )
    xn = x[0] + np.arange(count) * dx
    cols = z.reshape(z.shape[0], -1)
    zn = np.stack([np.interp(xn, x, c) for c in cols.T], axis=-1)
    return xn, zn.reshape((count, *z.shape[1:]))


def condition_profile(
    x, z, *, detrend: bool = True, highpass_wavelength: float | None = None, order: int = 2
) -> np.ndarray:
    """Detrended and/or high-passed heights of an equally spaced profile.

    Arguments:
        x: (N,) equally spaced distances, m.
        z: (N,) or (N, k) heights, m.
        detrend: remove the least-squares line of each track.
        highpass_wavelength: cut-off wavelength, m (> 2 dx), or None for no high-pass.
        order: Butterworth order of the zero-phase high-pass (applied twice: magnitude
            squared).

    Returns:
        heights, ``z``'s shape.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    cols = z.reshape(z.shape[0], -1).copy()
    if detrend:
        basis = np.stack([np.ones_like(x), x - x.mean()], axis=1)
        coef, *_ = np.linalg.lstsq(basis, cols, rcond=None)
        cols = cols - basis @ coef
    if highpass_wavelength is not None:
        dx = float(x[1] - x[0])
        if not (math.isfinite(highpass_wavelength) and highpass_wavelength > 2 * dx):
            raise ValueError(
                f"highpass_wavelength must be > 2 dx = {2 * dx:.4g} m, got {highpass_wavelength!r}"
            )
        n = np.fft.rfftfreq(cols.shape[0], d=dx)
        with np.errstate(divide="ignore"):
            gain = 1.0 / (1.0 + (1.0 / (highpass_wavelength * n)) ** (2 * order))
        gain[0] = 0.0
        cols = np.fft.irfft(np.fft.rfft(cols, axis=0) * gain[:, None], n=cols.shape[0], axis=0)
    return cols.reshape(z.shape)


def profile_psd(x, z, *, segment_length: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch spatial PSD of an equally spaced profile (one-sided, m^3).

    Arguments:
        x: (N,) equally spaced distances, m.
        z: (N,) or (N, k) heights, m.
        segment_length: Welch segment, m (default: the largest power-of-two number of samples
            giving at least 8 segments with 50 % overlap, at most 2^16 samples).

    Returns:
        ``(n, psd)``: spatial frequencies (M,), cycles/m, and the PSD (M,) or (M, k).
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    dx = float(x[1] - x[0])
    cols = z.reshape(z.shape[0], -1)
    total = cols.shape[0]
    if segment_length is None:
        nper = _default_segment(total)
    else:
        nper = int(round(segment_length / dx))
    if not 8 <= nper <= total:
        raise ValueError(f"segment_length must give 8..{total} samples, got {nper}")
    # Hann window, segments nper // 2 samples apart (50 % overlap; for an odd nper the
    # overlap is the larger half), each segment's mean removed, one-sided density.
    n, psd = scipy.signal.welch(
        cols, fs=1.0 / dx, window="hann", nperseg=nper, noverlap=nper - nper // 2, axis=0
    )
    return n, psd.reshape((n.shape[0], *z.shape[1:]))


def _sample_count(length: float, dx: float) -> int:
    """Samples of a profile ``length`` m long resampled at ``dx`` m (:func:`resample_profile`)."""
    return int(math.floor(length / dx * (1 + 1e-12))) + 1


def _default_segment(total: int) -> int:
    """Welch segment, samples: the largest power of two giving at least 8 half-overlapping
    segments of ``total`` samples, at most 2^16 (and at least 8)."""
    return min(2 ** int(math.floor(math.log2(max(total / 4.5, 8)))), 2**16)


def _default_band(n, dx: float) -> tuple[float, float]:
    """The fitted band, cycles/m: from 4 lines above zero to 1 / (8 dx), within ISO 8608's."""
    return max(4.0 * float(n[1]), 0.011), min(1.0 / (8.0 * dx), 2.83)


def _fits(length: float, dx: float) -> bool:
    """Whether the default :func:`road_class` fit of a ``length`` m profile at ``dx`` m finds
    two octave bands (the same arithmetic, on the PSD's frequency lines alone)."""
    total = _sample_count(length, dx)
    if total > MAX_PROFILE_SAMPLES:
        return True  # refused for its size, not its band
    nper = _default_segment(total)
    if nper > total:
        return False
    n = np.arange(nper // 2 + 1) / (nper * dx)
    lo, hi = _default_band(n, dx)
    if not 0 < lo < hi / 2:
        return False
    return _octave_means(n, np.ones(n.shape + (1,)), lo, hi)[0].size >= 2


def _three_digits(value: float, *, up: bool) -> float:
    """``value`` to three significant digits, rounded up or down (a limit that still holds)."""
    shown = float(f"{value:.3g}")
    if (shown < value) if up else (shown > value):
        step = 10 ** (math.floor(math.log10(value)) - 2)
        shown = float(f"{shown + step if up else shown - step:.3g}")
    return shown


def check_profile_sampling(length: float, dx: float, *, dx_name: str = "dx") -> None:
    """Refuse, before any work, a resampling step ``dx`` the profile's class estimate cannot use.

    Arguments:
        length: the profile's length, m.
        dx: the resampling step, m.
        dx_name: how the caller spells ``dx`` in messages (``"--dx"`` on the command line).

    Raises:
        ValueError: naming ``dx_name`` and the profile length in metres, with the step or
            length that would work: ``dx`` not finite and > 0, so fine that the profile would
            have more than :data:`MAX_PROFILE_SAMPLES` samples, so coarse that the Welch PSD
            has fewer than two octave bands to fit, or a profile too short at any step.
    """
    if not (math.isfinite(dx) and dx > 0):
        raise ValueError(f"{dx_name} must be > 0 m and finite, got {dx!r}")
    total = _sample_count(length, dx)
    if total > MAX_PROFILE_SAMPLES:
        raise ValueError(
            f"{dx_name} {dx:.4g} m is too fine for the {length:.6g} m profile: {total:.3g} "
            f"samples, over the {MAX_PROFILE_SAMPLES} allowed; use {dx_name} >= "
            f"{_three_digits(length / (MAX_PROFILE_SAMPLES - 1), up=True):.3g} m"
        )
    if _fits(length, dx):
        return
    fine = min(dx, 1.0 / (8.0 * 2.83))  # finer than this, the band's top stops at 2.83 /m
    if not _fits(length, fine):
        need = length
        while not _fits(need, fine) and need < 1e7:
            need *= 1.25
        raise ValueError(
            f"the profile is {length:.4g} m long, too short for the ISO 8608 class estimate: "
            f"two octave bands of its PSD need about {need:.3g} m (at {dx_name} {fine:.3g} m)"
        )
    lo, hi = fine, dx  # lo fits, hi does not: the coarsest step that fits, to 1 %
    while hi > lo * 1.01:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _fits(length, mid) else (lo, mid)
    raise ValueError(
        f"{dx_name} {dx:.4g} m is too coarse for the {length:.6g} m profile ({total} samples): "
        f"the ISO 8608 class estimate needs two octave bands of its PSD; use {dx_name} <= "
        f"{_three_digits(lo, up=False):.3g} m"
    )


def _octave_means(n, psd, lo, hi):
    centres, values = [], []
    edge = lo
    while edge * 2 <= hi * (1 + 1e-9):
        band = (n >= edge) & (n < 2 * edge)
        if band.sum() >= 2:
            centres.append(edge * math.sqrt(2))
            values.append(psd[band].mean(axis=0))
        edge *= 2
    return np.array(centres), np.array(values)


def road_class(x, z, *, band: tuple[float, float] | None = None, **psd_options) -> dict:
    """ISO 8608 class estimate of a profile from its Welch spatial PSD.

    Arguments:
        x: (N,) equally spaced distances, m.
        z: (N,) or (N, k) heights, m (condition them first if needed).
        band: spatial frequencies fitted, cycles/m (default: from 4 / segment length to
            1 / (8 dx), within ISO 8608's 0.011-2.83 where the profile allows).
        **psd_options: passed to :func:`profile_psd`.

    Returns:
        dict with, per track (lists of length k, or floats for (N,) heights): ``gd_n0`` (m^3,
        the fit with free waviness), ``waviness``, ``gd_n0_w2`` (m^3, w = 2 fixed) and ``class``
        (from ``gd_n0_w2``); and ``band`` (the fitted band, cycles/m). A flat track (a PSD of
        zero in a band) has ``gd_n0 = gd_n0_w2 = 0``, class A and waviness NaN (any fits).
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    n, psd = profile_psd(x, z, **psd_options)
    dx = float(x[1] - x[0])
    if band is None:
        band = _default_band(n, dx)
    lo, hi = float(band[0]), float(band[1])
    if not (0 < lo < hi / 2):
        shown = f"({lo:.4g}, {hi:.4g})"
        raise ValueError(f"band must span at least one octave, got {shown} cycles/m")
    centres, means = _octave_means(n, psd.reshape(n.shape[0], -1), lo, hi)
    if centres.size < 2:
        raise ValueError(
            f"the {float(x[-1] - x[0]):.4g} m profile is too short for two octave bands of its "
            "PSD (the ISO 8608 fit)"
        )
    t = np.log(centres / N0)
    out = {"gd_n0": [], "waviness": [], "gd_n0_w2": [], "class": [], "band": [lo, hi]}
    for mean in means.T:
        if not np.all(mean > 0):  # a flat track: no roughness at all, class A (G_d = 0)
            out["gd_n0"].append(0.0)
            out["waviness"].append(math.nan)  # any w fits a zero PSD
            out["gd_n0_w2"].append(0.0)
            out["class"].append("A")
            continue
        col = np.log(mean)
        slope, intercept = np.polyfit(t, col, 1)
        gd_w2 = float(np.exp(np.mean(col + 2.0 * t)))
        out["gd_n0"].append(float(np.exp(intercept)))
        out["waviness"].append(float(-slope))
        out["gd_n0_w2"].append(gd_w2)
        out["class"].append(_class_of(gd_w2))
    if z.ndim == 1:
        for key in ("gd_n0", "waviness", "gd_n0_w2", "class"):
            out[key] = out[key][0]
    return out


def _class_of(gd_n0: float) -> str:
    """ISO 8608 class whose range (geometric mean /2 .. x2) holds ``gd_n0`` (A below, H above)."""
    index = int(math.floor(math.log(gd_n0 / ISO8608_CLASSES["A"], 4) + 0.5))
    return "ABCDEFGH"[min(max(index, 0), 7)]
