"""Result tables (column name -> (n,) array) in CSV and NPZ files."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from .._io import atomic_path, check_writable_dir

__all__ = ["check_output_path", "write_table", "csv_writer", "read_table"]


def check_output_path(out) -> Path | None:
    if out is None:
        return None
    path = Path(out)
    _check_suffix(path)
    check_writable_dir(path)
    return path


def write_table(table: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Write a table (column name -> (n,) array) to ``.csv`` or ``.npz``, atomically.

    CSV: a header line of the column names, then one row per design; each float as the shortest
    text that reads back to the same float64 (``nan``, ``inf`` and ``-inf`` for non-finite
    ones), integer and boolean columns as integers.

    Raises:
        ValueError: for another suffix, columns of unequal length, or a missing or read-only
            folder (no file is left behind on any failure).
    """
    path = Path(path)
    if path.suffix.lower() == ".csv":
        with csv_writer(path, tuple(table)) as write:
            write(table)
        return path
    _check_suffix(path)
    cols = _columns(table, tuple(table))
    with atomic_path(path, what="table") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **cols)
    return path


@contextlib.contextmanager
def csv_writer(path: str | os.PathLike, names: tuple[str, ...]) -> Iterator[Callable]:
    """Write a CSV table of columns ``names`` in parts, atomically: yields ``write(part)``,
    which appends the next rows (a mapping name -> (m,) array, every column; a sweep formats a
    chunk's rows while the next chunk computes). The file appears at ``path`` when the block
    ends without an error, and nothing does otherwise. Format and errors as
    :func:`write_table`. (An NPZ cannot be appended to: :func:`write_table` writes it whole.)"""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise ValueError(f"output path {str(path)!r} must end in .csv")
    for name in names:
        if "," in name or "\n" in name:
            raise ValueError(f"column name {name!r} cannot hold a comma or a newline")
    with atomic_path(path, what="table") as tmp, open(tmp, "wb") as fh:
        fh.write((",".join(names) + "\n").encode())

        def write(part: Mapping[str, Any]) -> None:
            cols = _columns(part, names)
            if cols and len(next(iter(cols.values()))):
                rows = zip(*map(_csv_text, cols.values()), strict=True)
                fh.write(b"\n".join(map(b",".join, rows)) + b"\n")

        yield write


def _csv_text(values: np.ndarray) -> list[bytes]:
    """A column's values as CSV text, one per row: a float as its shortest text that reads back
    to the same float64 (orjson's, as ``repr``), an integer or boolean as an integer.

    orjson formats a whole array in C, 0.07 us a number against np.savetxt's 0.55 ("%.17g" in
    Python, row by row): a table of 20 000 rows x 33 columns is written in 0.17 s against 0.49
    (the rows joined in Python and the file synced are the rest); the CSV had been a sixth of
    the default sweep's wall time (issue 41, BENCHMARKS.md). It writes a non-finite float as
    ``null``: those are written by ``repr`` (``nan``, ``inf``, ``-inf``).
    """
    floating = np.issubdtype(values.dtype, np.floating)
    kind = np.float64 if floating else np.int8 if values.dtype == bool else np.int64
    values = np.ascontiguousarray(values, dtype=kind)
    text = orjson.dumps(values, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1].split(b",")
    if floating:
        for i in np.flatnonzero(~np.isfinite(values)):
            text[i] = repr(float(values[i])).encode()
    return text


def _check_suffix(path: Path) -> None:
    if path.suffix.lower() not in (".csv", ".npz"):
        raise ValueError(f"output path {str(path)!r} must end in .csv or .npz")


def _columns(table: Mapping[str, Any], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The columns ``names`` of ``table`` as arrays, checked to be (n,) of one length."""
    cols = {k: np.asarray(table[k]) for k in names}
    lengths = {v.shape for v in cols.values()}
    if len(lengths) > 1 or any(len(s) != 1 for s in lengths):
        raise ValueError(f"table columns must all be (n,) arrays, got shapes {sorted(lengths)}")
    return cols


def read_table(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a table written by :func:`write_table` (``.csv`` or ``.npz``).

    Raises:
        ValueError: if the file cannot be read or has another suffix.
    """
    path = Path(path)
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path) as data:
                return {k: data[k] for k in data.files}
        if path.suffix.lower() == ".csv":
            with open(path) as fh:
                names = fh.readline().strip().split(",")
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
            return {name: data[:, i] for i, name in enumerate(names)}
    except OSError as err:
        raise ValueError(f"table {str(path)!r} cannot be read: {err}") from None
    raise ValueError(f"table {str(path)!r} must end in .csv or .npz")
