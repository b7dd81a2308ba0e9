"""The Pareto front of two minimised objectives over a table of designs."""

from __future__ import annotations

import numpy as np

__all__ = ["pareto_front"]


def pareto_front(x: np.ndarray, y: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Indices of the designs no other design beats in both ``x`` and ``y`` (both minimised).

    Arguments:
        x, y: (n,) objectives (e.g. seat a_w and r.m.s. tyre-load ratio).
        mask: (n,) bool, the designs allowed on the front (e.g. the feasible ones); default all.

    Returns:
        indices into the inputs, sorted by increasing ``x`` (then ``y`` decreasing along the
        front); empty if no design is allowed.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return idx
    idx = idx[np.lexsort((y[idx], x[idx]))]  # by x, ties by y
    best = np.minimum.accumulate(y[idx])
    # A design is on the front iff its y is strictly below every y of a design with smaller x.
    on = np.concatenate([[True], y[idx][1:] < best[:-1]])
    return idx[on]
