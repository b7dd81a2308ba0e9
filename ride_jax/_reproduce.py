"""The paper's results, recomputed by ride_jax and set beside the printed numbers."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from . import _paper
from ._io import write_text_atomic
from ._modes import modes
from ._vehicle import Vehicle, paper_vehicle

__all__ = ["table3", "reproduce"]


def table3(vehicle: Vehicle | None = None) -> list[dict[str, Any]]:
    """Natural frequencies beside the paper's Table 3 (MATLAB and ADAMS/View columns).

    Modes are matched by label; the four wheel modes, which the paper does not assign to corners,
    are matched as sorted sets. Rows follow the paper's order.

    Returns:
        one dict per mode: ``label``, ``frequency_hz``, ``paper_matlab_hz``, ``paper_adams_hz``,
        ``rel_diff_matlab``, ``rel_diff_adams`` (ride_jax / paper - 1).
    """
    m = modes(paper_vehicle() if vehicle is None else vehicle)
    freq = dict(zip(m.labels, np.asarray(m.frequency_hz, dtype=float), strict=True))
    ours_wheels = sorted((f, lab) for lab, f in freq.items() if lab.startswith("wheel"))
    paper_wheels = sorted((mat, adams) for lab, mat, adams in _paper.TABLE3 if lab == "wheel")
    rows = []
    for label, mat, adams in _paper.TABLE3:
        if label == "wheel":
            continue
        rows.append((label, freq[label], mat, adams))
    for (f, lab), (mat, adams) in zip(ours_wheels, paper_wheels, strict=True):
        rows.append((lab, f, mat, adams))
    return [
        {
            "label": lab,
            "frequency_hz": float(f),
            "paper_matlab_hz": mat,
            "paper_adams_hz": adams,
            "rel_diff_matlab": float(f / mat - 1),
            "rel_diff_adams": float(f / adams - 1),
        }
        for lab, f, mat, adams in rows
    ]


def format_table3(rows: list[dict[str, Any]]) -> str:
    lines = [
        "Table 3: natural frequencies (Hz)",
        f"{'mode':<9}{'ride_jax':>10}{'MATLAB':>10}{'diff':>9}{'ADAMS':>11}{'diff':>9}",
    ]
    for r in rows:
        lines.append(
            f"{r['label']:<9}{r['frequency_hz']:>10.4f}{r['paper_matlab_hz']:>10.4f}"
            f"{100 * r['rel_diff_matlab']:>8.3f}%{r['paper_adams_hz']:>11.6f}"
            f"{100 * r['rel_diff_adams']:>8.3f}%"
        )
    return "\n".join(lines)


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def reproduce(
    out_dir: str | os.PathLike, *, vehicle: Vehicle | None = None, progress=None
) -> tuple[dict[str, Any], str]:
    """Recompute the paper's results, write them to ``out_dir`` and return them.

    Arguments:
        out_dir: folder for the CSV, JSON and PNG outputs (created if missing).
        vehicle: defaults to :func:`paper_vehicle`.
        progress: optional callable taking one line of progress text.

    Returns:
        ``(results, report)``: the JSON-able results and the human-readable report text.
    """
    say = progress or (lambda _msg: None)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    say("Table 3: natural frequencies")
    rows = table3(vehicle)
    write_text_atomic(out / "table3.csv", _csv_text(rows))
    results: dict[str, Any] = {"table3": rows}
    report = [format_table3(rows)]
    write_text_atomic(out / "reproduce.json", json.dumps(results, indent=2) + "\n")
    return results, "\n\n".join(report)
