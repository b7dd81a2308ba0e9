"""Figures: one consistent style (labelled axes with units, comfort bands shaded, paper values
marked), saved atomically as PNG.

matplotlib is imported lazily, with the non-interactive Agg backend unless one is already chosen,
so importing ride_jax never opens a window.
"""

from __future__ import annotations

import os
from pathlib import Path

from ._io import atomic_path

__all__ = ["new_figure", "save_figure", "shade_comfort_bands", "COMFORT_BANDS", "PAPER_STYLE"]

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

# --- comfort and frequency-domain figures (Comfort issue) --------------------------------------

# --- optimisation figures (Optimiser issue) -----------------------------------------------------

# --- sweep figures (Batch issue) ----------------------------------------------------------------
