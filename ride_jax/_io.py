"""File input and output: atomic writes, TOML/JSON reading and the one TOML writer.

Atomic output: a result file is either complete or absent, never half-written.

A command that writes several files (a table and its figure, an optimisation folder) runs its
work inside :func:`output_transaction`: every atomic write then stays in a hidden temporary
file until the command ends, and :func:`commit_outputs` renames them all at once. An interrupt
(Ctrl-C) before that calls :func:`discard_outputs`, so nothing of the command is left on disk.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import stat
import tempfile
import threading
import tomllib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

__all__ = [
    "write_text_atomic",
    "write_bytes_atomic",
    "atomic_path",
    "check_writable_dir",
    "read_toml_or_json",
    "toml_value",
    "to_toml",
    "output_transaction",
    "staged_dir",
    "commit_outputs",
    "discard_outputs",
    "check_output_file",
    "MAX_INPUT_BYTES",
    "MAX_DATA_BYTES",
    "read_input_bytes",
    "check_input_file",
    "outputs_committed",
]

MAX_INPUT_BYTES = 64 * 1024**2  # a vehicle or problem file is a few kB; refuse anything huge
# A measured profile or OpenCRG road: 256 MiB of text holds about 10 million points (a 500 km
# profile at 5 cm, or an OpenCRG grid of 1 km by 4 m at 1 by 2.5 cm); anything larger is refused.
MAX_DATA_BYTES = 256 * 1024**2

# The open transaction: temporary files and folders waiting to be renamed onto their targets.
# The lock makes commit and discard exclusive: an interrupt either waits for a commit in progress
# (so the outputs are complete) or removes everything (so none is left).
_LOCK = threading.RLock()
_pending: list[tuple[Path, Path]] | None = None  # (temporary, target) in creation order
_temporaries: set[Path] = set()  # every temporary path alive now (files and folders)
_committed = False  # the last transaction's outputs are all in place (see outputs_committed)


@contextlib.contextmanager
def output_transaction() -> Iterator[None]:
    """Defer every atomic write until :func:`commit_outputs`; discard them if the body raises."""
    global _pending, _committed
    with _LOCK:
        _pending = []
        _committed = False
    try:
        yield
    except BaseException:
        discard_outputs()
        raise
    commit_outputs()


def commit_outputs() -> None:
    """Rename every pending temporary file and folder onto its target (files first)."""
    global _pending, _committed
    with _LOCK:
        pending, _pending = _pending or [], None
        for tmp, target in sorted(pending, key=lambda p: p[0].is_dir()):
            os.replace(tmp, target)
            _temporaries.discard(tmp)
        _committed = True


def outputs_committed() -> bool:
    """Whether the last :func:`output_transaction` has committed (its outputs are complete): a
    signal handler that finds this true after :func:`discard_outputs` lets the command succeed."""
    with _LOCK:
        return _committed


def discard_outputs() -> None:
    """Remove every temporary file and folder not yet committed (safe from a signal handler)."""
    global _pending
    with _LOCK:
        for tmp in sorted(_temporaries, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):
                if tmp.is_dir() and not tmp.is_symlink():
                    shutil.rmtree(tmp, ignore_errors=True)
                else:
                    tmp.unlink()
        _temporaries.clear()
        _pending = None


def staged_dir(path: str | os.PathLike, *, what: str = "output folder") -> Path:
    """The folder to write ``path``'s files into: ``path`` itself if it exists, else a hidden
    temporary folder beside it that becomes ``path`` on commit (inside a transaction) or at once.

    Raises:
        ValueError: ``path`` exists and is not a folder, or its parent folder is missing or not
            writable.
    """
    path = Path(path)
    if path.is_dir():
        if not os.access(path, os.W_OK):
            raise ValueError(f"{what} {str(path)!r} is not writable")
        return path
    if path.exists():
        raise ValueError(f"{what} {str(path)!r} exists and is not a folder")
    folder = check_writable_dir(path, what=what)
    with _LOCK:
        if _pending is None:
            path.mkdir()
            return path
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=folder))
        _temporaries.add(tmp)
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it 0700; a plain mkdir honours umask
        _pending.append((tmp, path))
        return tmp


def check_output_file(path: str | os.PathLike, *, what: str, suffixes: tuple[str, ...]) -> Path:
    """Check an output file path before any work: suffix, not a folder, folder writable.

    Raises:
        ValueError: naming ``what``, the path and what is allowed.
    """
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {str(path)!r} must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a folder; give a file name")
    check_writable_dir(path, what=what)
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{what} {str(path)!r} exists and is not writable")
    return path


def check_writable_dir(path: str | os.PathLike, *, what: str = "output") -> Path:
    """Raise ValueError unless the folder that will hold ``path`` exists and is writable."""
    folder = Path(path).resolve().parent
    if not folder.is_dir():
        raise ValueError(f"{what} path {str(path)!r}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK) or _is_pseudo_fs(folder):
        raise ValueError(f"{what} path {str(path)!r}: folder {str(folder)!r} is not writable")
    return folder


def _is_pseudo_fs(folder: Path) -> bool:
    # /proc and /sys answer os.access() with "writable" for root, then refuse the file.
    return folder.parts[:2] in (("/", "proc"), ("/", "sys"))


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike, *, what: str = "output", now: bool = False
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    If the body raises, the temporary file is removed and ``path`` is left untouched. Inside an
    :func:`output_transaction` the rename waits for the commit, unless ``now`` (a file that is
    not the command's output, e.g. a cache entry).
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {str(path)!r} is a folder; give a file name")
    folder = check_writable_dir(path, what=what)
    with _LOCK:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=folder)
        os.close(fd)
        tmp_path = Path(tmp)
        _temporaries.add(tmp_path)
    # mkstemp creates the file 0600; give the result the permissions a plain open() would.
    os.chmod(tmp_path, 0o666 & ~_umask())
    try:
        yield tmp_path
        with _LOCK:
            if _pending is not None and not now:  # inside a transaction: renamed on commit
                _pending.append((tmp_path, path))
                return
            os.replace(tmp_path, path)
            _temporaries.discard(tmp_path)
    except BaseException:
        with _LOCK:
            with contextlib.suppress(OSError):
                tmp_path.unlink()
            _temporaries.discard(tmp_path)
        raise


def _umask() -> int:
    with _LOCK:  # os.umask can only be read by setting it: keep other threads' files out
        umask = os.umask(0o077)
        os.umask(umask)
    return umask


def _write(
    path: str | os.PathLike, writer: Callable[[IO], None], mode: str, now: bool = False
) -> None:
    with atomic_path(path, now=now) as tmp, open(tmp, mode) as fh:
        writer(fh)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    _write(path, lambda fh: fh.write(text), "w")


def write_bytes_atomic(path: str | os.PathLike, data: bytes, *, now: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (``now``: see :func:`atomic_path`)."""
    _write(path, lambda fh: fh.write(data), "wb", now)


def read_toml_or_json(path: str | os.PathLike, *, what: str) -> object:
    """Parse a ``.toml`` or ``.json`` input file.

    Raises:
        ValueError: naming ``what`` (e.g. "vehicle file") if it cannot be read or parsed, or has
            another suffix.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):  # before reading: /dev/zero has no end
        raise ValueError(f"{what} {str(path)!r} must end in .toml or .json")
    data = read_input_bytes(path, what=what)
    try:
        text = data.decode("utf-8").removeprefix("\ufeff")  # a byte-order mark, as editors write
    except UnicodeDecodeError as err:
        raise ValueError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {err.start}); a {suffix} file is "
            "expected"
        ) from None
    if "\x00" in text:
        raise ValueError(
            f"{what} {str(path)!r} is binary (contains NUL bytes); a {suffix} file is expected"
        )
    try:
        if suffix == ".toml":
            return tomllib.loads(text)
        if suffix == ".json":  # a repeated key is an error, as in TOML (not "the last wins")
            return json.loads(text, object_pairs_hook=_unique_keys)
    except ValueError as err:  # TOMLDecodeError, JSONDecodeError, a repeated JSON key
        raise ValueError(f"{what} {str(path)!r} does not parse: {err}") from None
    raise ValueError(f"{what} {str(path)!r} must end in .toml or .json")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key!r} is given twice (JSON objects need unique keys)")
        out[key] = value
    return out


def read_input_bytes(path: str | os.PathLike, *, what: str, max_bytes: int | None = None) -> bytes:
    """The bytes of an input file: a regular file of at most ``max_bytes``.

    Opened without blocking, so a FIFO or a device (which has no end, or waits for a writer)
    is refused at once instead of hanging the command.

    Raises:
        ValueError: naming ``what`` and the path, if it cannot be read, is not a regular file
            or is larger than ``max_bytes`` (default :data:`MAX_INPUT_BYTES`).
    """
    path = Path(path)
    max_bytes = MAX_INPUT_BYTES if max_bytes is None else max_bytes
    limit = f"{max_bytes / 1024**2:.0f} MiB"
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise ValueError(f"{what} {str(path)!r} cannot be read: {err.strerror}") from None
    try:
        _check_file_stat(os.fstat(fd), path, what, max_bytes)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(max_bytes + 1)
    except OSError as err:
        raise ValueError(f"{what} {str(path)!r} cannot be read: {err.strerror}") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise ValueError(f"{what} {str(path)!r} is larger than the {limit} allowed")
    return data


def check_input_file(path: str | os.PathLike, *, what: str, max_bytes: int | None = None) -> Path:
    """Check, without reading it, that ``path`` is a regular file of at most ``max_bytes``.

    Raises:
        ValueError: as :func:`read_input_bytes`.
    """
    path = Path(path)
    max_bytes = MAX_INPUT_BYTES if max_bytes is None else max_bytes
    try:
        info = os.stat(path)
    except OSError as err:
        raise ValueError(f"{what} {str(path)!r} cannot be read: {err.strerror}") from None
    _check_file_stat(info, path, what, max_bytes)
    return path


def _check_file_stat(info: os.stat_result, path, what: str, max_bytes: int) -> None:
    """A regular file (not a FIFO, which would block a read) of at most ``max_bytes``."""
    if not stat.S_ISREG(info.st_mode):
        kind = "a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "not a regular file"
        raise ValueError(f"{what} {str(path)!r} is {kind}; give a file")
    if info.st_size > max_bytes:
        raise ValueError(
            f"{what} {str(path)!r} is {info.st_size / 1024**2:.1f} MiB, larger than the "
            f"{max_bytes / 1024**2:.0f} MiB allowed"
        )


def toml_value(value: Any) -> str:
    """One TOML value: a bool, a string (JSON quoting is valid TOML), an int, a float
    (``repr``: the shortest digits that read back equal), or a list of those.

    Raises:
        ValueError: for anything else (a table belongs in :func:`to_toml`'s tables).
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int):  # a scenario's seed stays an integer
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} to TOML")


def to_toml(
    data: Mapping[str, Any], *, header: str, comments: Mapping[str, str] | None = None
) -> str:
    """A TOML document: ``header`` (a ``#`` comment line), the plain keys of ``data`` in order
    (each with its ``comments`` entry, if any, after ``#``), then its tables: a mapping as
    ``[key]``, a list of mappings as ``[[key]]``, each after a blank line.
    """
    comments = comments or {}
    lines = [header]
    tables = []
    for key, value in data.items():
        if isinstance(value, Mapping):
            tables.append((key, [value], f"[{key}]"))
        elif isinstance(value, list) and value and isinstance(value[0], Mapping):
            tables.append((key, value, f"[[{key}]]"))
        else:
            note = f"  # {comments[key]}" if key in comments else ""
            lines.append(f"{key} = {toml_value(value)}{note}")
    for _, rows, title in tables:
        for row in rows:
            lines.extend(["", title])
            lines.extend(f"{k} = {toml_value(v)}" for k, v in row.items())
    return "\n".join(lines) + "\n"
