"""ISO 2631-1 evaluation of a recorded seat acceleration: the record's checks, its file reader
and one report, the same as ``ride-jax comfort --method time`` gives a simulated seat.

The report is assembled from the one signal pipeline of :mod:`ride_jax._comfort.metrics`
(:func:`signal_report` per axis: a_w, MTVV, VDV, crest factor and the clause 6.3 check) and
:func:`ride_jax.signal_exposure_assessment` (A(8), daily VDV, Annex B, exponential MTVV, the
motion sickness dose of the vertical axis); nothing here weights or integrates a signal itself.

A record is a time column ``t`` (s) and one to three seat-surface accelerations ``x``, ``y``,
``z`` (m/s^2, the standard's basicentric axes: x Wd, y Wd, z Wk). It must be equally spaced,
without gaps or NaN, at least :data:`MIN_RECORD_S` long and sampled fast enough that its Nyquist
frequency reaches the top of the weighting band (:data:`WEIGHTING_BAND_HZ`, 80 Hz: a step of at
most 6.25 ms), the rule ``comfort --method time`` applies to ``--dt``.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from .exposure import AXIS_WEIGHTINGS, signal_exposure_assessment
from .metrics import comfort_band, signal_report, total_value
from .weighting import MAX_WEIGHTING_DT, WEIGHTING_BAND_HZ, carries_weighting_band

__all__ = ["MIN_RECORD_S", "SIGNAL_AXES", "check_record", "read_signal", "signal_comfort"]

SIGNAL_AXES = ("x", "y", "z")
# A few seconds: three running r.m.s. windows (tau = 1 s); Wk's and Wd's slowest poles (0.4 Hz
# band limit) still ring for about a second, so a shorter record has no steady part.
MIN_RECORD_S = 3.0
_SPACING_RTOL = 0.01  # steps within 1 % of the median: rounding of printed times, not jitter
_GAP_FACTOR = 1.5  # a step over 1.5 times the median is a gap (a lost sample or more)


def _row_of(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def check_record(t, signals: dict, source: str = "signal") -> tuple[np.ndarray, dict, float]:
    """Validate a record: ``(t, {axis: samples}, dt)`` as float arrays and the step (s).

    Arguments:
        t: (n,) sample times, s.
        signals: ``{"x"|"y"|"z": (n,)}`` accelerations, m/s^2 (at least one axis).
        source: what the messages name (a file name at the command line).

    Raises:
        ValueError: one line naming ``source`` and the column: NaN or infinite values, times not
            increasing, a gap, unequal spacing, fewer than :data:`MIN_RECORD_S`, or a step whose
            Nyquist frequency is below 80 Hz.
    """
    if not signals:
        raise ValueError(f"{source}: needs at least one of the columns x, y, z (m/s^2)")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"{source}: column t must be (n,) with n >= 2 samples, got {t.shape}")
    bad = ~np.isfinite(t)
    if bad.any():
        raise ValueError(f"{source}: column t has a NaN or infinite value at row {_row_of(bad)}")
    out = {}
    for axis in SIGNAL_AXES:
        if axis not in signals:
            continue
        a = np.asarray(signals[axis], dtype=float)
        if a.shape != t.shape:
            raise ValueError(
                f"{source}: column {axis} has shape {a.shape}, column t {t.shape}; they must match"
            )
        bad = ~np.isfinite(a)
        if bad.any():
            i = _row_of(bad)
            raise ValueError(
                f"{source}: column {axis} has a NaN or infinite value at row {i} (t = {t[i]:g} s)"
            )
        out[axis] = a
    unknown = set(signals) - set(SIGNAL_AXES)
    if unknown:
        raise ValueError(f"{source}: unknown axis {sorted(unknown)[0]!r}; valid: x, y, z")
    steps = np.diff(t)
    if not np.all(steps > 0):
        i = _row_of(~(steps > 0))
        raise ValueError(
            f"{source}: column t must increase, but row {i + 1} (t = {t[i + 1]:g} s) is not "
            f"after row {i} (t = {t[i]:g} s)"
        )
    step = float(np.median(steps))
    gap = steps > _GAP_FACTOR * step
    if gap.any():
        i = _row_of(gap)
        raise ValueError(
            f"{source}: column t has a gap of {steps[i]:.4g} s after row {i} (t = {t[i]:g} s), "
            f"{steps[i] / step:.3g} times the {step:.4g} s step (missing samples)"
        )
    uneven = np.abs(steps - step) > _SPACING_RTOL * step
    if uneven.any():
        raise ValueError(
            f"{source}: column t is unequally spaced: steps from {steps.min():.6g} to "
            f"{steps.max():.6g} s (first off the {step:.6g} s median at row {_row_of(uneven)}); "
            "resample the record onto one step"
        )
    dt = float((t[-1] - t[0]) / (t.shape[0] - 1))
    duration = t.shape[0] * dt
    if duration < MIN_RECORD_S:
        raise ValueError(
            f"{source}: column t spans {duration:.4g} s; an ISO 2631-1 evaluation needs at "
            f"least {MIN_RECORD_S:g} s"
        )
    if not carries_weighting_band(dt):
        raise ValueError(
            f"{source}: column t steps {dt:.4g} s ({1 / dt:.4g} Hz): its Nyquist frequency "
            f"{0.5 / dt:.4g} Hz is below {WEIGHTING_BAND_HZ:g} Hz, the top of ISO 2631-1's "
            f"weighting band (a step of at most {MAX_WEIGHTING_DT:g} s, "
            f"{2 * WEIGHTING_BAND_HZ:g} Hz)"
        )
    return t, out, dt


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _columns_csv(data: bytes, name: str) -> dict[str, np.ndarray]:
    """The named columns of a CSV with a header line (``#`` lines and blank lines skipped)."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{name}: not a UTF-8 text CSV file") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{name}: no header line (columns t and x, y and/or z)")
    header = [h.strip().lower() for h in lines[0].split(",")]
    if all(_is_number(h) for h in header):
        raise ValueError(f"{name}: the first line must name the columns (t and x, y and/or z)")
    try:
        table = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError:
        table = None
    if table is None or table.shape[1] != len(header):
        table = np.full((len(lines) - 1, len(header)), np.nan)
        for row, line in enumerate(lines[1:]):
            cells = line.split(",")
            if len(cells) != len(header):
                raise ValueError(
                    f"{name}: row {row} has {len(cells)} columns, the header {len(header)}"
                )
            for col, cell in enumerate(cells):
                try:
                    table[row, col] = float(cell) if cell.strip() else math.nan
                except ValueError:
                    raise ValueError(
                        f"{name}: column {header[col]} row {row}: {cell.strip()!r} is not a number"
                    ) from None
    return {h: table[:, i] for i, h in enumerate(header)}


def _columns_npz(data: bytes, name: str) -> dict[str, np.ndarray]:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as arrays:
            return {k.lower(): np.asarray(arrays[k], dtype=float) for k in arrays.files}
    except (ValueError, OSError, TypeError) as err:
        raise ValueError(f"{name}: not a readable .npz of numeric arrays ({err})") from None


def read_signal(path) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """Read and validate a recorded seat acceleration: ``(t, {axis: samples}, dt)``.

    Arguments:
        path: ``.csv`` (a header line naming the columns ``t`` and any of ``x``, ``y``, ``z``;
            other columns ignored) or ``.npz`` (arrays of those names); s and m/s^2. At most
            256 MiB (``ride_jax._io.MAX_DATA_BYTES``).

    Raises:
        ValueError: one line naming the file (and the column): unreadable, too large, not a
            regular file, no ``t`` or no axis column, and every check of :func:`check_record`.
    """
    from .._io import MAX_DATA_BYTES, read_input_bytes

    p = Path(path)
    name = f"--signal {str(path)!r}"
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise ValueError(f"{name} must end in .csv or .npz")
    data = read_input_bytes(p, what="--signal", max_bytes=MAX_DATA_BYTES)
    columns = _columns_csv(data, name) if suffix == ".csv" else _columns_npz(data, name)
    if "t" not in columns:
        raise ValueError(
            f"{name}: no column t (time, s); it has {', '.join(columns) or 'no columns'}"
        )
    signals = {a: columns[a] for a in SIGNAL_AXES if a in columns}
    return check_record(columns["t"], signals, name)


def signal_comfort(t, x=None, y=None, z=None, *, exposure_h: float = 8.0, source: str = "signal"):
    """ISO 2631-1 evaluation of recorded seat-surface accelerations, as one report.

    Each axis is weighted over the whole record (x, y Wd; z Wk; the filter starting from rest)
    and evaluated over all of it: the keys ``comfort --method time`` reports for a simulated
    seat.

    Arguments:
        t: (n,) sample times, s (equally spaced, Nyquist >= 80 Hz, >= 3 s).
        x, y, z: (n,) accelerations, m/s^2, or ``None`` for an axis not recorded (at least one).
        exposure_h: daily exposure time for A(8), the daily VDV, Annex B and the motion
            sickness dose, h (0-24].
        source: the name error messages give the record (a file name).

    Returns:
        a dict of plain values: ``axes``, ``duration_s``, ``dt_s``; ``seat``: the z axis's
        ``aw``, ``mtvv``, ``vdv``, ``crest_factor``, ``mtvv_ratio``, ``vdv_ratio``,
        ``basic_method_adequate``, its Annex C ``band`` and ``bands`` (``None`` without z),
        ``aw_x``, ``aw_y``, ``aw_z`` (``None`` for an axis not recorded), ``total_value``
        (clause 6.5, k = 1, over the recorded axes) with its ``total_value_band(s)``, and ``x``,
        ``y``: those axes' metrics; ``exposure``: :class:`ride_jax.ExposureAssessment` as a dict
        with ``msdv_band_hz`` (``None``) and ``msdv_note`` (the record-length caveat).

    Raises:
        ValueError: as :func:`check_record` and :func:`ride_jax.signal_exposure_assessment`.
    """
    given = {a: s for a, s in zip(SIGNAL_AXES, (x, y, z), strict=True) if s is not None}
    t, signals, dt = check_record(t, given, source)
    metrics = {a: signal_report(s, dt, AXIS_WEIGHTINGS[a]) for a, s in signals.items()}
    aw = {a: float(metrics[a]["aw"]) if a in metrics else None for a in SIGNAL_AXES}
    tv = float(total_value(*(v or 0.0 for v in aw.values()), kind="comfort"))
    tv_band = comfort_band(tv)
    seat: dict = dict.fromkeys(
        ("aw", "mtvv", "vdv", "crest_factor", "mtvv_ratio", "vdv_ratio", "basic_method_adequate")
    )
    seat.update(metrics.get("z", {}), band=None, bands=None)
    if "z" in metrics:
        band = comfort_band(seat["aw"])
        seat.update(band=band.main, bands=list(band.all))
    seat.update(
        aw_x=aw["x"],
        aw_y=aw["y"],
        aw_z=aw["z"],
        total_value=tv,
        total_value_band=tv_band.main,
        total_value_bands=list(tv_band.all),
    )
    seat.update({a: metrics[a] for a in ("x", "y") if a in metrics})
    exposure = signal_exposure_assessment(signals, dt, exposure_h).to_dict()
    duration = t.shape[0] * dt
    exposure["msdv_band_hz"] = None
    exposure["msdv_note"] = (
        f"a_wf from {duration:.4g} s of recorded seat acceleration; Wf reaches 0.08 Hz (12 s "
        "periods), so a record of several minutes is needed for a stable value"
        if "z" in signals
        else "no z axis recorded: no motion sickness dose"
    )
    return {
        "axes": list(signals),
        "duration_s": duration,
        "dt_s": dt,
        "seat": seat,
        "exposure": exposure,
    }
