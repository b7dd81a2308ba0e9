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

__all__ = ["resample_profile", "condition_profile", "profile_psd", "road_class"]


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
    count = int(math.floor((x[-1] - x[0]) / dx * (1 + 1e-12))) + 1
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
        nper = 2 ** int(math.floor(math.log2(max(total / 4.5, 8))))
        nper = min(nper, 2**16)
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
        (from ``gd_n0_w2``); and ``band`` (the fitted band, cycles/m).
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    n, psd = profile_psd(x, z, **psd_options)
    dx = float(x[1] - x[0])
    if band is None:
        lo = max(4.0 * n[1], 0.011)
        hi = min(1.0 / (8.0 * dx), 2.83)
        band = (lo, hi)
    lo, hi = float(band[0]), float(band[1])
    if not (0 < lo < hi / 2):
        raise ValueError(f"band must span at least one octave, got {band!r} cycles/m")
    centres, means = _octave_means(n, psd.reshape(n.shape[0], -1), lo, hi)
    if centres.size < 2:
        raise ValueError("road_class: the profile is too short for two octave bands")
    t = np.log(centres / N0)
    out = {"gd_n0": [], "waviness": [], "gd_n0_w2": [], "class": [], "band": [lo, hi]}
    for col in np.log(means).T:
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
