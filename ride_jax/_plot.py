"""Figures: one consistent style (labelled axes with units, comfort bands shaded, paper values
marked), saved atomically as PNG.

matplotlib is imported lazily, with the non-interactive Agg backend unless one is already chosen,
so importing ride_jax never opens a window.
"""

from __future__ import annotations

import os
from pathlib import Path

from ._io import atomic_path

__all__ = [
    "new_figure",
    "save_figure",
    "shade_comfort_bands",
    "COMFORT_BANDS",
    "PAPER_STYLE",
    "plot_sweep",
]

# ISO 2631-1 Annex C comfort reactions, m/s^2 (the bands overlap on purpose).
COMFORT_BANDS: tuple[tuple[str, float, float], ...] = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, float("inf")),
)
_BAND_COLOURS = ("#1a9850", "#91cf60", "#d9ef8b", "#fee08b", "#fc8d59", "#d73027")
# Paper values are drawn as black crosses / dashed lines on every reproduction plot.
PAPER_STYLE = dict(color="black", marker="x", linestyle="none", markersize=8, label="paper")


def _pyplot():
    import matplotlib

    if "matplotlib.pyplot" not in __import__("sys").modules:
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


def shade_comfort_bands(
    ax, *, axis: str = "y", upper: float | None = None, alpha: float = 0.18, labels: bool = True
) -> None:
    """Shade the ISO 2631-1 Annex C comfort bands along ``axis`` ("x" or "y") of ``ax``."""
    top = upper if upper is not None else (ax.get_ylim()[1] if axis == "y" else ax.get_xlim()[1])
    span = ax.axhspan if axis == "y" else ax.axvspan
    # Draw the non-overlapping lower edges so overlaps don't stack colours.
    edges = [lo for _, lo, _ in COMFORT_BANDS[1:]]
    lows = [0.0, *edges]
    highs = [*edges, max(top, COMFORT_BANDS[-1][1] if COMFORT_BANDS[-1][1] < 1e9 else top)]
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
    import numpy as np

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
        ax.set_ylim(max(top * 1e-7, 1e-14), top * 3)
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
    import numpy as np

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
    import numpy as np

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

# --- optimisation figures (Optimiser issue) -----------------------------------------------------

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
    import numpy as np

    from ._batch import _BAND_EDGES, COMFORT_BAND_NAMES, pareto_front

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
            label=f"{name} ({count})",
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
