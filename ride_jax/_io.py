"""Atomic file output: a result file is either complete or absent, never half-written."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

__all__ = [
    "write_text_atomic",
    "write_bytes_atomic",
    "atomic_path",
    "check_writable_dir",
    "read_toml_or_json",
]


def check_writable_dir(path: str | os.PathLike, *, what: str = "output") -> Path:
    """Raise ValueError unless the folder that will hold ``path`` exists and is writable."""
    folder = Path(path).resolve().parent
    if not folder.is_dir():
        raise ValueError(f"{what} path {str(path)!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"{what} path {str(path)!r}: folder {str(folder)!r} is not writable")
    return folder


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, what: str = "output") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    If the body raises, the temporary file is removed and ``path`` is left untouched.
    """
    path = Path(path)
    folder = check_writable_dir(path, what=what)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=folder)
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp creates the file 0600; give the result the permissions a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _write(path: str | os.PathLike, writer: Callable[[IO], None], mode: str) -> None:
    with atomic_path(path) as tmp, open(tmp, mode) as fh:
        writer(fh)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    _write(path, lambda fh: fh.write(text), "w")


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    _write(path, lambda fh: fh.write(data), "wb")


def read_toml_or_json(path: str | os.PathLike, *, what: str) -> object:
    """Parse a ``.toml`` or ``.json`` input file.

    Raises:
        ValueError: naming ``what`` (e.g. "vehicle file") if it cannot be read or parsed, or has
            another suffix.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ValueError(f"{what} {str(path)!r} cannot be read: {err.strerror}") from None
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            return tomllib.loads(text)
        if suffix == ".json":
            return json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{what} {str(path)!r} does not parse: {err}") from None
    raise ValueError(f"{what} {str(path)!r} must end in .toml or .json")
