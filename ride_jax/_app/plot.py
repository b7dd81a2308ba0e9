"""Figures: one consistent style (labelled axes with units, comfort bands shaded, paper values
marked), saved atomically as PNG.

matplotlib is imported lazily, with the non-interactive Agg backend unless one is already chosen
(``MPLBACKEND``, pyplot imported, or a Jupyter kernel, where figures show inline), so importing
ride_jax never opens a window.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from .._comfort.metrics import ANNEX_C_BANDS, MAIN_BAND_EDGES
from .._design.pareto import pareto_front
from .._io import atomic_path
from .._model.modes import modes
from .._response.frequency import psd_curves, transmissibility
from . import paper as _paper

__all__ = [
    "new_figure",
    "save_figure",
    "shade_comfort_bands",
    "COMFORT_BANDS",
    "PAPER_STYLE",
    "plot_sweep",
    "plot_modes",
    "plot_transmissibility",
    "plot_seat_psd",
    "plot_comfort",
    "plot_seat_axes_psd",
    "plot_seat_card",
    "plot_seat_comfort",
    "draw_iri_along_road",
    "plot_signal_comfort",
]

# ISO 2631-1 Annex C comfort reactions, m/s^2 (the bands overlap on purpose), from _comfort.
COMFORT_BANDS = ANNEX_C_BANDS
COMFORT_BAND_NAMES = tuple(name for name, _, _ in ANNEX_C_BANDS)
# Main reaction i is [_BAND_EDGES[i], _BAND_EDGES[i + 1]) m/s^2 (ride_jax.comfort_band).
_BAND_EDGES = (0.0, *MAIN_BAND_EDGES)
_BAND_COLOURS = ("#1a9850", "#91cf60", "#d9ef8b", "#fee08b", "#fc8d59", "#d73027")
# Paper values are drawn as black crosses / dashed lines on every reproduction plot.
PAPER_STYLE = dict(color="black", marker="x", linestyle="none", markersize=8, label="paper")


def _pyplot():
    # Lazy: matplotlib costs ~0.5 s to import and must pick its backend first (module docstring).
    import matplotlib

    # Agg unless the user chose a backend (MPLBACKEND, pyplot already imported, a Jupyter kernel).
    chosen = os.environ.get("MPLBACKEND") or "ipykernel" in sys.modules
    if not chosen and "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def new_figure(
    nrows: int = 1, ncols: int = 1, *, width: float = 7.0, height: float = 4.0, **kwargs
):
    """A figure and axes in the house style (grid on, readable at README size)."""
    plt = _pyplot()
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(width, height), constrained_layout=True, **kwargs
    )
    for ax in getattr(axes, "flat", [axes]):
        ax.grid(True, alpha=0.3)
    return fig, axes


def _require_finite(values, what: str) -> None:
    """One clear error when data a plot would scale its axes by are not finite."""
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError(
            f"cannot plot {what}: its values are not finite (got {values.ravel()[:4].tolist()}); "
            "check the design (ride_jax.design_check) and the inputs"
        )


def _limits(lo, hi, what: str) -> tuple[float, float]:
    """Axis limits computed from data, checked finite (:func:`_require_finite`)."""
    _require_finite([lo, hi], what)
    return float(lo), float(hi)


def shade_comfort_bands(
    ax, *, axis: str = "y", upper: float | None = None, alpha: float = 0.18, labels: bool = True
) -> None:
    """Shade the ISO 2631-1 Annex C comfort bands along ``axis`` ("x" or "y") of ``ax``."""
    top = upper if upper is not None else (ax.get_ylim()[1] if axis == "y" else ax.get_xlim()[1])
    span = ax.axhspan if axis == "y" else ax.axvspan
    # Annex C's ranges overlap; shade each band where it is the main reaction (boundaries at the
    # geometric means of the overlaps, as ride_jax.comfort_band), so colours never stack.
    lows = [0.0, *MAIN_BAND_EDGES]
    highs = [*MAIN_BAND_EDGES, top]
    for (name, _, _), lo, hi, colour in zip(COMFORT_BANDS, lows, highs, _BAND_COLOURS, strict=True):
        if lo >= top:
            break
        span(lo, min(hi, top), color=colour, alpha=alpha, lw=0, label=name if labels else None)


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG atomically (no half-written file) and close it."""
    plt = _pyplot()
    path = Path(path)
    with atomic_path(path, what="figure") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


# --- time-domain figures (Time-domain issue) ---------------------------------------------------


def plot_displacement_spectra(t, displacements, natural_hz, path, *, f_max: float = 12.0):
    """Amplitude spectrum (FFT) of each DOF's displacement with its natural frequency marked.

    Arguments:
        t: (n,) uniformly spaced times, s.
        displacements: dict DOF label -> ((n,) signal, unit); one panel each.
        natural_hz: dict DOF label -> natural frequency of that DOF's mode, Hz (all are drawn
            faintly in every panel, the panel's own one bold).
        path: PNG file.
    """
    t = np.asarray(t)
    n_panels = len(displacements)
    ncols = 2
    nrows = (n_panels + 1) // ncols
    fig, axes = new_figure(nrows, ncols, width=10.0, height=1.9 * nrows + 0.8, sharex=True)
    freq = np.fft.rfftfreq(t.size, t[1] - t[0])
    keep = freq <= f_max
    for ax, (label, (y, unit)) in zip(axes.flat, displacements.items(), strict=False):
        amp = 2 * np.abs(np.fft.rfft(np.asarray(y) - np.mean(y))) / t.size
        ax.semilogy(freq[keep], np.maximum(amp[keep], 1e-14), lw=0.9, color="C0")
        for other, f in natural_hz.items():
            own = other == label
            style = dict(color="C3", lw=1.4, ls="-") if own else dict(color="0.6", lw=0.6, ls=":")
            ax.axvline(f, **style)
        if label in natural_hz:
            ax.annotate(
                f"{natural_hz[label]:.3f} Hz",
                (natural_hz[label], 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, -12),
                textcoords="offset points",
                color="C3",
                fontsize=8,
            )
        top = amp[keep].max()
        ax.set_ylim(*_limits(max(top * 1e-7, 1e-14), top * 3, "the displacement spectra"))
        ax.set_title(label, fontsize=9, loc="left")
        ax.set_ylabel(unit, fontsize=8)
    for ax in list(axes.flat)[n_panels:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("frequency (Hz)")
    fig.suptitle("Amplitude spectrum of each displacement; red: the DOF's natural frequency")
    return save_figure(fig, path)


def plot_time_histories(t, panels, path, *, title: str | None = None):
    """Stacked time histories, one panel each, with optional paper reference levels.

    Arguments:
        t: (n,) times, s.
        panels: list of ``(label, y, unit, paper)``: ``y`` (n,) in ``unit``; ``paper`` is None,
            a steady-state peak (drawn at ±peak) or a ``("pp", value)`` peak-to-peak band drawn
            about the last 10 s mean.
        path: PNG file.
    """
    t = np.asarray(t)
    fig, axes = new_figure(len(panels), 1, width=9.0, height=2.1 * len(panels) + 0.6, sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (label, y, unit, paper) in zip(axes, panels, strict=True):
        y = np.asarray(y)
        ax.plot(t, y, lw=0.8, color="C0", label="ride_jax")
        if paper is not None:
            if isinstance(paper, tuple):
                centre = float(np.mean(y[t >= t[-1] - 10.0]))
                levels = (centre - paper[1] / 2, centre + paper[1] / 2)
                text = f"paper {paper[1]:g} {unit} peak to peak"
            else:
                levels = (-paper, paper)
                text = f"paper ±{paper:g} {unit}"
            for level in levels:
                ax.axhline(level, color="black", ls="--", lw=0.9)
            ax.plot([], [], color="black", ls="--", lw=0.9, label=text)
            ax.legend(loc="upper right", fontsize=8)
        ax.set_ylabel(f"{label}\n({unit})", fontsize=9)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def plot_response(response, path, *, title: str | None = None):
    """The six headline channels of a :class:`ride_jax.Response` (single run) as a PNG."""
    panels = []
    for name, label, unit, scale in (
        ("head_acc", "head acc.", "m/s^2", 1.0),
        ("body_acc", "body acc.", "m/s^2", 1.0),
        ("seat_acc", "seat acc.", "m/s^2", 1.0),
        ("bounce", "bounce", "mm", 1e3),
        ("pitch", "pitch", "deg", 180 / np.pi),
        ("roll", "roll", "deg", 180 / np.pi),
    ):
        if name in response.channels:
            panels.append((label, np.asarray(response[name]) * scale, unit, None))
    return plot_time_histories(response.t, panels, path, title=title)


# --- comfort and frequency-domain figures (Comfort issue) --------------------------------------


def plot_figure14(vehicle, path: str | os.PathLike, *, rows: list[dict]) -> Path:
    """The paper's Figure 14 and Table 5: wheel and bounce transmissibility on its road.

    Left: |displacement| / |road| against frequency for identical tracks with the rear wheels
    delayed by wheelbase / (80 km/h); the paper's Table 5 amplitudes (per 1 mm of road) marked
    at 0.8 Hz. Right: the 0.8 Hz amplitudes side by side (ride_jax, MATLAB, ADAMS/View).

    Arguments:
        vehicle: a single :class:`ride_jax.Vehicle`.
        path: PNG file.
        rows: the Table 5 comparison rows (``ride_jax.table5(vehicle)``), passed in so that the
            plots do not depend on the reproduction module.

    Returns:
        ``path``.
    """
    sc = _paper.SCENARIO
    speed = sc["speed_kmh"] / 3.6
    chans = tuple(r["channel"] for r in rows)
    f = np.geomspace(0.1, 30.0, 900)
    gain = np.asarray(transmissibility(vehicle, f, speed=speed, channels=chans))
    fig, (ax, bx) = new_figure(1, 2, width=11.0, height=4.6, gridspec_kw={"width_ratios": [3, 2]})
    colours = ("C0", "C1", "C2", "C3", "black")
    for j, r in enumerate(rows):
        lw, ls = (2.0, "-") if r["channel"] == "bounce" else (1.2, ("-", "--", ":", "-.")[j % 4])
        ax.loglog(
            f, gain[:, j], color=colours[j], lw=lw, ls=ls, label=f"{r['name']} ({r['channel']})"
        )
    f0 = sc["frequency_hz"]
    ax.axvline(f0, color="0.3", ls=":", lw=0.9)
    ax.plot(
        [f0] * len(rows),
        [r["paper_matlab_mm"] for r in rows],
        **{**PAPER_STYLE, "label": "paper MATLAB (amplitude per 1 mm)"},
    )
    ax.plot(
        [f0] * len(rows),
        [r["paper_adams_mm"] for r in rows],
        color="C3",
        marker="+",
        ls="none",
        markersize=10,
        label="paper ADAMS/View",
    )
    ax.axhline(1.0, color="0.5", lw=0.8)
    ax.set_xlim(0.1, 30.0)
    ax.set_ylim(1e-2, 40.0)
    ticks = (0.1, 0.2, 0.5, 0.8, 2, 5, 10, 20)
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.set_xlabel("road frequency (Hz)")
    ax.set_ylabel("|displacement| / |road displacement| (m/m)")
    ax.set_title(
        f"Figure 14: transmissibility at {sc['speed_kmh']:g} km/h "
        "(identical tracks, rear delay L/v)",
        fontsize=10,
    )
    ax.legend(fontsize=7.5, loc="lower left", framealpha=0.9)
    y = np.arange(len(rows))
    for k, (key, colour, lab) in enumerate(
        (
            ("amplitude_mm", "C0", "ride_jax (exact steady state)"),
            ("paper_matlab_mm", "0.25", "paper MATLAB"),
            ("paper_adams_mm", "C3", "paper ADAMS/View"),
        )
    ):
        vals = [r[key] for r in rows]
        bx.barh(y + (1 - k) * 0.27, vals, height=0.25, color=colour, label=lab)
        for yi, val in zip(y, vals, strict=True):
            bx.annotate(
                f"{val:.3f}",
                (val, yi + (1 - k) * 0.27),
                xytext=(3, 0),
                textcoords="offset points",
                fontsize=7,
                va="center",
            )
    bx.set_yticks(y, [r["name"] for r in rows])
    bx.invert_yaxis()
    bx.set_xlim(
        *_limits(
            0, 1.25 * max(max(r["amplitude_mm"], r["paper_matlab_mm"]) for r in rows), "Table 5"
        )
    )
    bx.set_xlabel(f"amplitude at {f0:g} Hz on the 1 mm road (mm)")
    bx.set_title("Table 5: steady-state amplitudes", fontsize=10)
    bx.legend(fontsize=7.5, loc="upper right", framealpha=0.9)
    return save_figure(fig, path)


# --- optimisation figures (Optimiser issue) -----------------------------------------------------


def plot_optimisation_history(result, path: str | os.PathLike) -> Path:
    """Objective, largest normalised constraint and design (relative to its bounds) per inner
    step of an :class:`ride_jax.OptimiseResult`, outer iterations marked; saved as PNG."""
    h = result.history
    steps = np.arange(1, len(h.objective) + 1)
    fig, axes = new_figure(3, 1, width=7.0, height=7.5, sharex=True)
    axes[0].plot(steps, h.objective, color="C0")
    axes[0].set_ylabel("objective")
    if result.problem.objective_kind == "comfort":
        axes[0].set_ylabel("J (m/s$^2$)")
        shade_comfort_bands(axes[0], upper=float(np.nanmax(h.objective, initial=1.0)) * 1.05)
        axes[0].legend(fontsize=7, loc="upper right")
    if h.constraints.shape[1]:
        axes[1].plot(steps, np.max(h.constraints, axis=1), color="C3")
    axes[1].axhline(0.0, color="black", lw=0.8)
    axes[1].set_ylabel("max g (feasible <= 0)")
    lo, hi = result.problem.lower, result.problem.upper
    log = result.problem.log_scale
    rel = (
        np.where(log, np.log(h.x / lo) / np.log(hi / lo), (h.x - lo) / (hi - lo))
        if len(h.x)
        else np.zeros((0, len(lo)))
    )
    for i, name in enumerate(result.problem.variable_names):
        axes[2].plot(steps, rel[:, i], label=name)
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].set_ylabel("design (0 lower, 1 upper bound)")
    axes[2].set_xlabel("inner step")
    axes[2].legend(fontsize=7, ncol=2)
    for ax in axes:
        for k in np.flatnonzero(np.diff(h.outer)) + 1.5:
            ax.axvline(k, color="0.6", lw=0.6, ls=":")
    axes[0].set_title(
        f"{result.method}: {result.status}, J {result.objective_initial:.3f} -> "
        f"{result.objective:.3f}",
        fontsize=10,
    )
    return save_figure(fig, path)


def plot_pareto(fronts, path: str | os.PathLike, *, marks=None) -> Path:
    """Comfort J against each :class:`ride_jax.ParetoFront` in ``fronts`` (one panel each), the
    ISO 2631-1 comfort bands shaded; ``marks`` is ``{label: {"tyre_load": x, "susp_travel": x,
    "comfort": J}}`` of designs to mark (e.g. the initial design). Saved as PNG."""
    fronts = list(fronts)
    fig, axes = new_figure(1, len(fronts), width=5.0 * len(fronts), height=4.2, squeeze=False)
    for ax, front in zip(axes[0], fronts, strict=True):
        ok = front.feasible
        scale = 1e3 if front.against == "susp_travel" else 1.0
        ax.plot(front.measure[ok] * scale, front.comfort[ok], "o-", color="C0", label="front")
        for i, (name, mark) in enumerate((marks or {}).items()):
            if front.against in mark:
                ax.plot(
                    mark[front.against] * scale, mark["comfort"], "s", color=f"C{i + 1}", label=name
                )
        top = float(np.max(front.comfort[ok], initial=1.0)) * 1.15
        for mark in (marks or {}).values():
            top = max(top, mark["comfort"] * 1.1)
        ax.set_ylim(*_limits(0.0, top, "the Pareto fronts"))
        shade_comfort_bands(ax, upper=top, labels=ax is axes[0][0])
        ax.set_ylabel("J = sqrt((a_w,seat$^2$ + a_w,head$^2$)/2) (m/s$^2$)")
        ax.set_xlabel(
            "max r.m.s. dynamic tyre load / static load"
            if front.against == "tyre_load"
            else "max r.m.s. suspension deflection (mm)"
        )
        ax.legend(fontsize=7)
    return save_figure(fig, path)


# --- sweep figures (Batch issue) ----------------------------------------------------------------


def plot_sweep(
    table, path: str | os.PathLike, *, title: str | None = None, max_points: int = 20000
):
    """The designs of a sweep in the comfort / road-holding plane, saved as PNG.

    x: seat a_w (m/s^2); y: r.m.s. over the four corners of the dynamic tyre-load ratio. Points
    are coloured by ISO 2631-1 comfort band (filled: feasible, hollow: infeasible, when the table
    has a ``feasible`` column); the Pareto front of the feasible designs is drawn in black. At
    most ``max_points`` designs are drawn (an even subsample, the front always complete).

    Arguments:
        table: a table of :func:`ride_jax.evaluate` with ``seat_aw`` and ``tyre_load_ratio_1..4``.
        path: PNG path (written atomically).
        title: figure title.
        max_points: cap on the plotted points.

    Raises:
        ValueError: if the table lacks the columns.
    """
    need = ["seat_aw", *(f"tyre_load_ratio_{c}" for c in range(1, 5))]
    missing = [c for c in need if c not in table]
    if missing:
        raise ValueError(f"the sweep figure needs column {missing[0]!r}; add it to --metrics")
    x = np.asarray(table["seat_aw"], dtype=float)
    y = np.sqrt(np.mean([np.asarray(table[c], dtype=float) ** 2 for c in need[1:]], axis=0))
    n = x.size
    band = np.searchsorted(np.asarray(_BAND_EDGES), x, side="right") - 1
    has_feasible = "feasible" in table
    feasible = np.asarray(table["feasible"], bool) if has_feasible else np.ones(n, bool)
    front = pareto_front(x, y, feasible)
    shown = np.arange(n) if n <= max_points else np.linspace(0, n - 1, max_points).astype(int)
    fig, ax = new_figure(width=7.5, height=5.0)
    size = 14 if shown.size <= 2000 else 5
    for b, name in enumerate(COMFORT_BAND_NAMES):
        sel = shown[band[shown] == b]
        if sel.size == 0:
            continue
        count = int(np.sum(band == b))
        ok, bad = sel[feasible[sel]], sel[~feasible[sel]]
        colour = _BAND_COLOURS[b]
        ax.scatter(
            x[ok],
            y[ok],
            s=size,
            color=colour,
            edgecolors="0.35",
            linewidths=0.3,
            label=f"{name} ({count})" if ok.size else None,  # else the hollow ones carry it
            rasterized=True,
            zorder=2,
        )
        if bad.size:
            ax.scatter(
                x[bad],
                y[bad],
                s=size,
                facecolors="none",
                edgecolors=colour,
                linewidths=0.6,
                rasterized=True,
                zorder=1,
                label=None if ok.size else f"{name} ({count})",
            )
    if front.size:
        what = "feasible Pareto front" if has_feasible else "Pareto front"
        ax.plot(
            x[front],
            y[front],
            color="black",
            lw=1.6,
            marker="o",
            ms=3.5,
            zorder=3,
            label=f"{what} ({front.size})",
        )
    for edge in _BAND_EDGES[1:]:
        if x.min() <= edge <= x.max():
            ax.axvline(edge, color="0.5", lw=0.7, ls=":", zorder=0)
    ax.set_xlabel("seat a_w, ISO 2631-1 Wk-weighted r.m.s. (m/s$^2$)")
    ax.set_ylabel("r.m.s. dynamic tyre load / static load")
    note = "filled: feasible, hollow: infeasible" if has_feasible else ""
    ax.set_title(title or "sweep: comfort vs road holding", fontsize=11)
    if note:
        ax.text(
            0.99,
            0.01,
            note,
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=8,
            color="0.3",
        )
    ax.legend(
        fontsize=8,
        loc="upper right",
        framealpha=0.9,
        title="comfort band (designs)",
        title_fontsize=8,
    )
    return save_figure(fig, path)


# --- notebook and gallery figures (Notebooks issue) --------------------------------------------

_DISPLACEMENT_LABELS = {
    "bounce": "sprung-mass bounce",
    "z_seat": "seat",
    "z_body": "driver body",
    "z_head": "driver head",
    "z_wheel_1": "wheel 1 (front left)",
    "z_wheel_2": "wheel 2 (front right)",
    "z_wheel_3": "wheel 3 (rear right)",
    "z_wheel_4": "wheel 4 (rear left)",
}


def _finish(fig, path):
    """Save and close ``fig`` when ``path`` is given (returning the path), else return ``fig``."""
    return fig if path is None else save_figure(fig, path)


def plot_modes(vehicle, *, paper: bool = False, path: str | os.PathLike | None = None):
    """Natural frequencies and damping ratios of a vehicle's ten modes.

    The left panel places each mode on a frequency axis with Griffin's 0.5-4 Hz band (where a
    seat amplifies the body's motion) shaded; with ``paper=True`` the paper's Table 3 (MATLAB and
    ADAMS/View) is marked and a right panel shows ride_jax's relative difference from each.

    Arguments:
        vehicle: a single :class:`ride_jax.Vehicle`.
        paper: mark the paper's Table 3 (only meaningful for the paper's vehicle).
        path: PNG file; ``None`` returns the figure instead.

    Returns:
        the matplotlib Figure, or ``path`` once saved.
    """

    m = modes(vehicle)
    freq = np.asarray(m.frequency_hz, dtype=float)
    zeta = np.asarray(m.damping_ratio, dtype=float)
    labels = list(m.labels)
    order = np.argsort(freq)
    ncols = 2 if paper else 1
    fig, axes = new_figure(
        1,
        ncols,
        width=10.0 if paper else 7.0,
        height=4.2,
        squeeze=False,
        gridspec_kw={"width_ratios": [3, 2]} if paper else None,
    )
    ax = axes[0, 0]
    y = np.arange(len(order))
    ax.axvspan(
        0.5,
        4.0,
        color="#fee08b",
        alpha=0.45,
        lw=0,
        label="0.5-4 Hz: a seat mode here amplifies (Griffin)",
    )
    ax.scatter(freq[order], y, color="C0", s=36, zorder=3, label="ride_jax")
    for yi, i in zip(y, order, strict=True):
        ax.annotate(
            f"{freq[i]:.4f} Hz, ζ={zeta[i]:.3f}",
            (freq[i], yi),
            xytext=(7, -3),
            textcoords="offset points",
            fontsize=7.5,
        )
    if paper:
        by_label = dict(zip(labels, freq.tolist(), strict=True))
        rows = {lab: (mat, adams) for lab, _, mat, adams in _paper.match_table3(by_label)}
        mat = [rows[labels[i]][0] for i in order]
        adams = [rows[labels[i]][1] for i in order]
        ax.scatter(mat, y, marker="x", color="black", s=60, zorder=4, label="paper, MATLAB")
        ax.scatter(adams, y, marker="+", color="C3", s=80, zorder=4, label="paper, ADAMS/View")
    ax.set_xscale("log")
    ax.set_xlim(0.3, 40.0)
    ticks = [0.5, 1, 2, 4, 10, 20]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.set_yticks(y, [labels[i] for i in order])
    ax.set_xlabel("undamped natural frequency (Hz)")
    ax.set_title("Natural frequencies and damping ratios", fontsize=10)
    ax.legend(fontsize=7.5, loc="upper left", framealpha=0.9)
    if paper:
        ax2 = axes[0, 1]
        d_mat = [100 * (freq[i] / rows[labels[i]][0] - 1) for i in order]
        d_adams = [100 * (freq[i] / rows[labels[i]][1] - 1) for i in order]
        ax2.barh(y + 0.2, d_mat, height=0.38, color="0.25", label="vs paper MATLAB")
        ax2.barh(y - 0.2, d_adams, height=0.38, color="C3", label="vs paper ADAMS/View")
        for yi, dm, da in zip(y, d_mat, d_adams, strict=True):
            for off, d in ((0.2, dm), (-0.2, da)):
                if abs(d) < 0.01:  # the MATLAB column agrees to its printed decimals
                    continue
                ax2.annotate(
                    f"{d:+.3f}",
                    (d, yi + off),
                    xytext=(3 if d >= 0 else -3, 0),
                    textcoords="offset points",
                    fontsize=6.5,
                    va="center",
                    ha="left" if d >= 0 else "right",
                )
        ax2.axvline(0.0, color="black", lw=0.8)
        lim = 1.35 * max(map(abs, d_mat + d_adams))
        ax2.set_xlim(-lim, lim)
        ax2.set_yticks(y, [labels[i] for i in order])
        ax2.set_xlabel("ride_jax / paper - 1 (%)")
        ax2.set_title("Difference from the paper's Table 3", fontsize=10)
        ax2.text(
            0.02,
            0.5,
            "bars under 0.01 % are not labelled",
            transform=ax2.transAxes,
            fontsize=7,
            color="0.35",
        )
        ax2.legend(fontsize=7.5, loc="upper left", framealpha=0.9)
    return _finish(fig, path)


def plot_transmissibility(
    vehicles,
    *,
    speed: float,
    channels: tuple[str, ...] = ("bounce", "z_seat", "z_head", "z_wheel_1", "z_wheel_3"),
    f_range: tuple[float, float] = (0.1, 30.0),
    paper: bool = False,
    path: str | os.PathLike | None = None,
):
    """Displacement transmissibility from the road (identical tracks, rear delay), like Fig. 14.

    Arguments:
        vehicles: a :class:`ride_jax.Vehicle`, or a dict ``{legend label: Vehicle}`` to compare
            designs (drawn solid, dashed, dotted, ...).
        speed: forward speed, m/s (sets the rear-wheel delay).
        channels: displacement channels (``bounce``, ``z_seat``, ``z_body``, ``z_head``,
            ``z_wheel_1`` .. ``z_wheel_4``).
        f_range: frequency range, Hz.
        paper: mark the paper's Table 5 amplitudes (1 mm road at 0.8 Hz) as gains.
        path: PNG file; ``None`` returns the figure.

    Returns:
        the matplotlib Figure, or ``path`` once saved.

    Raises:
        ValueError: for a channel that is not a displacement.
    """

    bad = [c for c in channels if c not in _DISPLACEMENT_LABELS]
    if bad:
        raise ValueError(
            f"channels must be displacements ({', '.join(_DISPLACEMENT_LABELS)}), got {bad[0]!r}"
        )
    designs = vehicles if isinstance(vehicles, dict) else {"": vehicles}
    f = np.geomspace(f_range[0], f_range[1], 800)
    fig, ax = new_figure(width=7.5, height=4.4)
    styles = ("-", "--", ":", "-.")
    for k, (_, vehicle) in enumerate(designs.items()):
        gain = np.asarray(transmissibility(vehicle, f, speed=speed, channels=tuple(channels)))
        for j, c in enumerate(channels):
            label = _DISPLACEMENT_LABELS[c] if k == 0 else None
            ax.loglog(f, gain[:, j], color=f"C{j}", ls=styles[k % 4], lw=1.3, label=label)
    if len(designs) > 1:
        for k, name in enumerate(designs):
            ax.plot([], [], color="0.2", ls=styles[k % 4], lw=1.3, label=name)
    ax.axhline(1.0, color="0.4", lw=0.8)
    if paper:
        sc = _paper.SCENARIO
        amp_mm = 1e3 * sc["amplitude_m"]
        marks = [(r[0], r[3] / amp_mm) for r in _paper.TABLE5]
        ax.axvline(sc["frequency_hz"], color="black", ls=":", lw=0.9)
        ax.plot(
            [sc["frequency_hz"]] * len(marks),
            [g for _, g in marks],
            **{**PAPER_STYLE, "label": "paper Table 5 (amplitude / 1 mm road at 0.8 Hz)"},
        )
    ax.set_xlim(*f_range)
    ax.set_ylim(1e-4, None)
    ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50) if f_range[0] <= t <= f_range[1]]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.set_xlabel("road frequency (Hz)")
    ax.set_ylabel("|displacement| / |road displacement| (m/m)")
    ax.set_title(
        f"Transmissibility from the road at {3.6 * speed:g} km/h (rear delay L/v)", fontsize=10
    )
    ax.legend(fontsize=7.5, loc="lower left", framealpha=0.9)
    return _finish(fig, path)


SEAT_PSD_RANGE_HZ = (0.3, 80.0)  # plot_seat_psd's default frequency range


def _psd_frequencies(f_range: tuple[float, float]) -> np.ndarray:
    return np.geomspace(f_range[0], f_range[1], 900)


def _psd_curves(vehicle, road, speed, channel: str, f: np.ndarray):
    """Unweighted and Wk-weighted PSD of ``channel`` at ``f``, its a_w, and |Wk| at ``f``."""
    raw, wk, a_w, w_k = psd_curves(vehicle, road, f, speed=speed, channel=channel)
    return np.asarray(raw), np.asarray(wk), float(a_w), np.asarray(w_k)


def prepare_figures(vehicle=None, road=None, *, speed: float | None = None) -> None:
    """Import matplotlib and, given a design, compile (or load) the programs
    :func:`plot_seat_psd` runs by default for designs shaped like ``vehicle``; nothing is drawn.
    A command calls it while its main computation runs (``ride-jax optimise``: the optimiser's
    ``while_running``), so that its figures are drawn at once afterwards."""
    _pyplot()
    if vehicle is not None:
        f = _psd_frequencies(SEAT_PSD_RANGE_HZ)
        _psd_curves(vehicle, road, speed, "seat_acc", f)


def plot_seat_psd(
    vehicles,
    road,
    *,
    speed: float,
    channel: str = "seat_acc",
    f_range: tuple[float, float] = SEAT_PSD_RANGE_HZ,
    path: str | os.PathLike | None = None,
):
    """Seat (or head) acceleration PSD on an ISO 8608 road, unweighted and ISO 2631-1 Wk weighted.

    The Wk weighting ``|W_k(f)|`` is drawn on the right axis; the legend gives each design's
    weighted r.m.s. a_w (the area under its weighted PSD over the road band).

    Arguments:
        vehicles: a :class:`ride_jax.Vehicle` or a dict ``{legend label: Vehicle}``.
        road: :class:`ride_jax.ISO8608Road`.
        speed: forward speed, m/s.
        channel: ``"seat_acc"`` or ``"head_acc"``.
        f_range: frequency range, Hz.
        path: PNG file; ``None`` returns the figure.

    Returns:
        the matplotlib Figure, or ``path`` once saved.
    """

    if channel not in ("seat_acc", "head_acc"):
        raise ValueError(f"channel must be 'seat_acc' or 'head_acc', got {channel!r}")
    designs = vehicles if isinstance(vehicles, dict) else {"": vehicles}
    if not designs:
        raise ValueError("vehicles must hold at least one design, got an empty dict")
    f = _psd_frequencies(f_range)
    curves = {
        name: _psd_curves(vehicle, road, speed, channel, f) for name, vehicle in designs.items()
    }
    w_k = next(iter(curves.values()))[3]  # |Wk| at f: the same for every design
    fig, ax = new_figure(width=7.5, height=4.4)
    what = "seat" if channel == "seat_acc" else "head"
    for k, (name, (raw, wk, a_w, _)) in enumerate(curves.items()):
        tag = f"{name}: " if name else ""
        ax.loglog(f, raw, color=f"C{k}", lw=0.9, ls="--", alpha=0.8, label=f"{tag}unweighted")
        ax.loglog(f, wk, color=f"C{k}", lw=1.6, label=f"{tag}Wk weighted, a_w = {a_w:.3f} m/s$^2$")
    top = ax.get_ylim()[1]
    ax.set_ylim(*_limits(top * 1e-8, top, "the seat PSD"))
    ax.set_xlim(*f_range)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"{what} acceleration PSD ((m/s$^2$)$^2$/Hz)")
    twin = ax.twinx()
    twin.semilogx(f, w_k, color="0.45", lw=1.0, ls=":")
    twin.set_ylim(0.0, 1.25)
    ticks = [t for t in (0.5, 1, 2, 5, 10, 20, 50, 80) if f_range[0] <= t <= f_range[1]]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.set_xlim(*f_range)
    twin.set_ylabel("ISO 2631-1 weighting |W$_k$| (dotted)", color="0.35")
    ax.set_title(
        f"{what.capitalize()} acceleration on ISO 8608 G$_d$(n$_0$) = "
        f"{float(road.gd_n0) * 1e6:g}e-6 m$^3$ at {3.6 * speed:g} km/h",
        fontsize=10,
    )
    ax.legend(fontsize=7.5, loc="lower left", framealpha=0.9)
    return _finish(fig, path)


def plot_comfort(
    values,
    *,
    title: str | None = None,
    reference: tuple[str, float, float] | None = None,
    path: str | os.PathLike | None = None,
):
    """Where designs fall among the ISO 2631-1 Annex C comfort bands.

    Arguments:
        values: dict ``{row label: a_w in m/s^2}`` or ``{row label: {marker label: a_w}}`` (several
            markers per row, e.g. seat and head).
        title: figure title.
        reference: optional ``(label, low, high)`` range to mark on every row (m/s^2), e.g.
            Griffin's 0.1-0.45 m/s^2 for 24 h exposure.
        path: PNG file; ``None`` returns the figure.

    Returns:
        the matplotlib Figure, or ``path`` once saved.
    """
    rows = {k: (v if isinstance(v, dict) else {"a_w": v}) for k, v in values.items()}
    every = [float(a) for v in rows.values() for a in v.values()]
    _require_finite(every, "the comfort bands")
    top = max(2.5, 1.3 * max(every))
    low = min(0.1, 0.7 * min(every))
    fig, ax = new_figure(width=7.5, height=1.2 + 0.5 * len(rows))
    ax.set_xscale("log")
    ax.set_xlim(*_limits(low, top, "the comfort bands"))
    shade_comfort_bands(ax, axis="x", upper=top, alpha=0.35)
    ticks = [t for t in (0.05, 0.1, 0.2, 0.315, 0.5, 0.8, 1.25, 2, 3, 5, 10, 20) if low <= t <= top]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    markers = ("o", "s", "^", "D")
    seen = {}
    for y, (_, marks) in enumerate(rows.items()):
        n = len(marks)
        for k, (name, a) in enumerate(marks.items()):
            yk = y + 0.32 * (k - (n - 1) / 2) / max(n - 1, 1) if n > 1 else y
            ax.plot(
                [float(a)],
                [yk],
                marker=markers[k % 4],
                color=f"C{k}",
                ls="none",
                ms=6.5,
                markeredgecolor="black",
                label=None if name in seen else name,
                zorder=3,
            )
            seen[name] = True
            ax.annotate(
                f"{float(a):.3g}",
                (float(a), yk),
                xytext=(6, -3),
                textcoords="offset points",
                fontsize=7.5,
            )
    if reference is not None:
        label, lo, hi = reference
        ax.axvline(lo, color="black", ls="--", lw=0.8)
        ax.axvline(hi, color="black", ls="--", lw=0.8, label=label)
    ax.set_yticks(range(len(rows)), list(rows))
    ax.set_ylim(-0.7, len(rows) - 0.3)
    ax.invert_yaxis()
    ax.set_xlabel("ISO 2631-1 Wk-weighted r.m.s. acceleration a_w (m/s$^2$)")
    ax.set_title(title or "Comfort (ISO 2631-1 Annex C bands)", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), framealpha=0.9)
    return _finish(fig, path)


def plot_seat_and_lift_off(
    vehicle,
    path: str | os.PathLike,
    *,
    resonance_hz: float,
    transmissibility_peak: float,
    lift_off: list[float],
    lift_off_label: str = "Gaussian probability",
    title: str | None = None,
) -> Path:
    """Where a person would rather look: seat transmissibility and tyre lift-off per corner.

    Left: floor-to-seat transmissibility ``|seat_acc / floor_acc|`` (log-log) with the occupied
    seat resonance marked and Griffin's amplifying 0.5-4 Hz band shaded. Right: lift-off per corner
    (percent, log scale) against the 0.1 % line above which the linear answer is optimistic.

    Arguments:
        vehicle: a single :class:`ride_jax.Vehicle`.
        path: PNG file.
        resonance_hz, transmissibility_peak: from :func:`ride_jax.seat_resonance` (passed in so
            that the plot does not recompute them).
        lift_off: (4,) probabilities or time fractions, corners 1-4.
        lift_off_label: what ``lift_off`` is (axis label).
        title: optional figure title.

    Returns:
        ``path``.
    """
    from .._comfort.metrics import GRIFFIN_AMPLIFYING_SEAT_HZ
    from .._response.lift_off import LIFT_OFF_WARNING
    from .._response.seat import seat_transmissibility

    f = np.geomspace(0.1, 40.0, 800)
    gain = np.asarray(seat_transmissibility(vehicle, f))
    fig, (ax, bx) = new_figure(1, 2, width=10.5, height=4.2, gridspec_kw={"width_ratios": [3, 2]})
    ax.axvspan(*GRIFFIN_AMPLIFYING_SEAT_HZ, color="C3", alpha=0.08, label="Griffin 0.5-4 Hz")
    ax.loglog(f, gain, color="C0", lw=1.6, label="|seat acc. / floor acc.|")
    ax.axhline(1.0, color="0.5", lw=0.7, ls=":")
    ax.plot(
        [resonance_hz],
        [transmissibility_peak],
        "o",
        color="C3",
        label=f"occupied-seat resonance {resonance_hz:.3g} Hz, x{transmissibility_peak:.3g}",
    )
    ax.set_xlabel("frequency, Hz")
    ax.set_ylabel("floor-to-seat transmissibility")
    ax.legend(fontsize=7)
    pct = 100 * np.clip(np.asarray(lift_off, dtype=float), 1e-6, None)
    bx.bar(range(1, 5), pct, color=["C1" if p > 100 * LIFT_OFF_WARNING else "C2" for p in pct])
    bx.axhline(100 * LIFT_OFF_WARNING, color="C3", ls="--", lw=1.0, label="0.1 %: warning")
    bx.set_yscale("log")
    bx.set_xticks(range(1, 5), ["1 FL", "2 FR", "3 RR", "4 RL"])
    bx.set_xlabel("corner")
    bx.set_ylabel(f"tyre lift-off, % ({lift_off_label})")
    bx.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return _finish(fig, path)


# --- whole-body seat comfort (issue 16) -----------------------------------------------------------

_AXIS_STYLE = {"x": ("C0", "x fore-aft, Wd"), "y": ("C2", "y lateral, Wd"), "z": ("C3", "z, Wk")}


def plot_seat_axes_psd(
    psd,
    *,
    aw: dict | None = None,
    title: str | None = None,
    ax=None,
    path: str | os.PathLike | None = None,
):
    """Weighted PSD of the three seat-surface axes (x, y Wd; z Wk) on one log-log axis.

    Arguments:
        psd: ``(freq_hz (n,), {"x": (n,), "y": (n,), "z": (n,)})`` weighted one-sided PSDs,
            (m/s^2)^2/Hz (:func:`ride_jax._response.whole_body.seat_axes_psd` for a stationary
            road, or a
            Welch estimate of weighted time signals).
        aw: optional ``{"x": a_wx, "y": a_wy, "z": a_wz}`` m/s^2 for the legend.
        title: axis title.
        ax: draw into this matplotlib axis (then ``path`` is ignored and the axis is returned).
        path: PNG file; ``None`` returns the figure.

    Returns:
        the axis (when ``ax`` is given), the figure, or ``path`` once saved.
    """
    f, curves = psd
    own = ax is None
    if own:
        fig, ax = new_figure(width=7.0, height=4.2)
    for axis, values in curves.items():
        colour, label = _AXIS_STYLE[axis]
        if aw is not None and axis in aw:
            label += f", a_w = {float(aw[axis]):.3f} m/s$^2$"
        ax.loglog(f, np.maximum(np.asarray(values), 1e-300), color=colour, lw=1.4, label=label)
    top = ax.get_ylim()[1]
    ax.set_ylim(*_limits(top * 1e-6, top, "the seat-axis PSDs"))
    ax.set_xlim(float(np.min(f)), float(np.max(f)))
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("weighted seat PSD ((m/s$^2$)$^2$/Hz)")
    ax.set_title(title or "Seat surface, ISO 2631-1 weighted", fontsize=10)
    ax.legend(fontsize=7.5, loc="lower left", framealpha=0.9)
    if not own:
        return ax
    return _finish(fig, path)


def plot_seat_card(
    seat: dict,
    *,
    exposure: dict | None = None,
    seat_frequency_hz: float | None = None,
    seat_transmissibility: float | None = None,
    resonance_hz: float | None = None,
    title: str | None = None,
    ax=None,
    path: str | os.PathLike | None = None,
):
    """Seat-comfort card: the three axes and the total value among the Annex C bands, with the
    band, SEAT, the seat resonance and the daily exposure as text.

    Arguments:
        seat: the ``seat`` entry of ``ride-jax comfort --json`` (``aw_x``, ``aw_y``, ``aw_z``,
            ``total_value``, ``total_value_band``; m/s^2).
        exposure: its ``exposure`` entry (optional).
        seat_frequency_hz: seat natural frequency (undamped mode labelled ``seat``), Hz.
        seat_transmissibility: SEAT, the seat effective amplitude transmissibility (ratio of the
            Wk a_w on the seat to that on the floor; :func:`ride_jax.seat_factor`); ``None``
            prints "n/a".
        resonance_hz: the occupied-seat resonance, the peak of the floor-to-seat
            transmissibility (:func:`ride_jax.seat_resonance`), Hz; ``None`` prints "n/a".
        title, ax, path: as :func:`plot_seat_axes_psd`.

    Returns:
        the axis (when ``ax`` is given), the figure, or ``path`` once saved.
    """
    values = {
        "x (Wd)": seat["aw_x"],
        "y (Wd)": seat["aw_y"],
        "z (Wk)": seat["aw_z"],
        "total value": seat["total_value"],
    }
    own = ax is None
    if own:
        fig, ax = new_figure(width=7.0, height=3.6)
    every = [float(a) for a in values.values()]
    _require_finite(every, "the comfort bands")
    top = max(2.5, 1.3 * max(every))
    low = min(0.05, 0.7 * max(min(every), 1e-3))
    ax.set_xscale("log")
    ax.set_xlim(*_limits(low, top, "the comfort bands"))
    shade_comfort_bands(ax, axis="x", upper=top, alpha=0.35, labels=False)
    for y, (name, a) in enumerate(values.items()):
        colour = "black" if name == "total value" else "C0"
        ax.barh(y, float(a) - low, left=low, height=0.55, color=colour, alpha=0.75)
        ax.annotate(f"{float(a):.3g}", (float(a), y), xytext=(4, -3), textcoords="offset points")
    ax.set_yticks(range(len(values)), list(values))
    ax.invert_yaxis()
    ticks = [t for t in (0.05, 0.1, 0.2, 0.315, 0.5, 0.8, 1.25, 2, 3, 5, 10) if low <= t <= top]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("weighted r.m.s. acceleration (m/s$^2$), Annex C bands shaded")
    lines = [f"total value: {seat['total_value']:.3g} m/s$^2$, {seat['total_value_band']}"]
    seat_text = "n/a" if seat_transmissibility is None else f"{float(seat_transmissibility):.3g}"
    res = resonance_hz if resonance_hz is not None else seat_frequency_hz
    res_text = "n/a" if res is None else f"{float(res):.3g} Hz"
    lines.append(f"SEAT {seat_text}; seat resonance {res_text}")
    if exposure:
        lines.append(
            f"{exposure['exposure_h']:g} h: A(8) {exposure['a8']:.3g} m/s$^2$ "
            f"({exposure['a8_verdict']}), VDV {exposure['vdv']:.3g} ({exposure['vdv_verdict']})"
        )
    ax.set_title(title or "Seat comfort (ISO 2631-1)", fontsize=10)
    ax.text(
        0.99,
        0.97,
        "\n".join(lines),
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=7.5,
        bbox=dict(facecolor="white", alpha=0.85, lw=0.5),
    )
    if not own:
        return ax
    return _finish(fig, path)


def plot_seat_comfort(
    psd,
    seat: dict,
    path: str | os.PathLike | None = None,
    *,
    title: str | None = None,
    **card,
):
    """Per-axis weighted seat PSD above the seat-comfort card, one figure (``comfort --seat-card``).

    Arguments:
        psd: as :func:`plot_seat_axes_psd`.
        seat: as :func:`plot_seat_card`; ``card``: its keyword arguments (exposure,
            seat_frequency_hz, seat_transmissibility, resonance_hz).
        path: PNG file; ``None`` returns the figure.
        title: figure title.
    """
    fig, axes = new_figure(2, 1, width=7.5, height=7.6, height_ratios=(1.3, 1.0))
    aw = {"x": seat["aw_x"], "y": seat["aw_y"], "z": seat["aw_z"]}
    plot_seat_axes_psd(psd, aw=aw, title=title, ax=axes[0])
    plot_seat_card(seat, ax=axes[1], **card)
    return _finish(fig, path)


# --- model calibration (issue 40) ----------------------------------------------------------------


def plot_fit(result, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """Measured against fitted histories of a :class:`ride_jax.FitResult`, one panel a channel.

    Arguments:
        result: what :func:`ride_jax.fit` returned (its ``t``, ``measured``, ``fitted``,
            ``residual_rms``).
        path: PNG file.
        title: figure title (default: the estimates).
    """
    t = np.asarray(result.t)
    names = list(result.measured)
    fig, axes = new_figure(len(names), 1, width=9.0, height=2.0 * len(names) + 0.8, sharex=True)
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, names, strict=True):
        measured, fitted = np.asarray(result.measured[name]), np.asarray(result.fitted[name])
        _require_finite(fitted, f"the fitted {name}")
        ax.plot(t, measured, lw=0.7, color="0.55", label="measured")
        ax.plot(t, fitted, lw=0.9, color="C0", label="fitted")
        ax.set_ylabel(name, fontsize=9)
        ax.text(
            0.01,
            0.95,
            f"residual r.m.s. {result.residual_rms[name]:.3g}",
            transform=ax.transAxes,
            fontsize=8,
            va="top",
        )
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title is None:
        title = ", ".join(f"{k} = {v:.4g}" for k, v in result.estimates.items())
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


# --- measured data (issue 40) -------------------------------------------------------------------


def draw_iri_along_road(ax, rows: list[dict], tracks: list[str]):
    """The IRI of consecutive segments along the road, one step line per track, on ``ax``.

    Arguments:
        rows: :func:`ride_jax.iri_segments` rows with ``iri_m_per_km`` a list (one per track).
        tracks: the track names, in the order of each row's values.

    Returns:
        ``ax``.
    """
    edges = np.array([rows[0]["start_m"]] + [r["end_m"] for r in rows])
    values = np.array([r["iri_m_per_km"] for r in rows], dtype=float).reshape(len(rows), -1)
    _require_finite(values, "the IRI by segment")
    for i, name in enumerate(tracks):
        ax.stairs(values[:, i], edges, baseline=None, lw=1.2, label=f"{name} track")
    ax.set_xlabel("distance along the profile (m)")
    ax.set_ylabel("IRI (m/km)")
    length = float(np.median(np.diff(edges)))
    ax.set_title(f"IRI by {length:g} m segment (ASTM E1926, one golden-car run)", fontsize=9)
    ax.set_ylim(0.0, 1.15 * float(values.max()) if values.max() > 0 else 1.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def plot_signal_comfort(psd, running, seat: dict, path, *, title: str | None = None) -> Path:
    """A recorded seat acceleration: each axis's weighted PSD and its running r.m.s.

    Arguments:
        psd: ``(freq_hz (n,), {axis: (n,)})`` Welch PSDs of the weighted axes, (m/s^2)^2/Hz.
        running: ``(t (m,), {axis: (m,)})`` running r.m.s. (1 s windows, at their ends), m/s^2.
        seat: the ``seat`` entry of :func:`ride_jax._comfort.recorded.signal_comfort` (the
            a_w of the legend, the total value of the title).
        path: PNG file. title: figure title.

    Returns:
        ``path`` once saved.
    """
    fig, (ax_psd, ax_run) = new_figure(2, 1, width=7.0, height=7.5)
    aw = {a: seat[f"aw_{a}"] for a in psd[1]}
    plot_seat_axes_psd(psd, aw=aw, ax=ax_psd, title="weighted PSD (x, y Wd; z Wk)")
    t, curves = running
    peak = max(float(np.max(np.asarray(v))) for v in curves.values())
    _require_finite([peak], "the running r.m.s.")
    for axis, values in curves.items():
        colour, label = _AXIS_STYLE[axis]
        ax_run.plot(t, values, color=colour, lw=1.0, label=label)
    ax_run.set_xlim(float(t[0]), float(t[-1]))
    ax_run.set_ylim(0.0, 1.1 * peak if peak > 0 else 1.0)
    shade_comfort_bands(ax_run, labels=False)
    ax_run.set_xlabel("time (s)")
    ax_run.set_ylabel("running r.m.s., 1 s (m/s$^2$)")
    ax_run.legend(fontsize=7.5, loc="upper right", framealpha=0.9)
    fig.suptitle(
        (title + ": " if title else "")
        + f"total value {seat['total_value']:.3g} m/s$^2$ ({seat['total_value_band']})",
        fontsize=10,
    )
    return save_figure(fig, path)
