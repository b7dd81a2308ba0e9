"""Progress reporting for long commands: one line on stderr, rewritten in place on a terminal."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """A minimal progress bar: ``with Progress(total, "sweep") as p: p.update(n)``.

    Writes to stderr; on a terminal the line is redrawn, otherwise a line is printed at most
    every ``every`` seconds and at the end. ``enabled=False`` silences it.
    """

    def __init__(
        self,
        total: int,
        desc: str,
        *,
        unit: str = "",
        enabled: bool = True,
        every: float = 2.0,
        stream=None,
    ):
        self.total = max(int(total), 1)
        self.desc = desc
        self.unit = unit
        self.enabled = enabled
        self.every = every
        self.stream = stream or sys.stderr
        self.count = 0
        self._start = time.perf_counter()
        self._last = -float("inf")
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1, *, note: str = "") -> None:
        self.count += n
        now = time.perf_counter()
        if self.enabled and (
            self._tty or now - self._last >= self.every or self.count >= self.total
        ):
            self._last = now
            self._draw(note)

    def _draw(self, note: str) -> None:
        elapsed = time.perf_counter() - self._start
        frac = min(self.count / self.total, 1.0)
        bar = "#" * int(24 * frac)
        rate = self.count / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.count) / rate if rate > 0 else float("nan")
        line = (
            f"{self.desc}: [{bar:<24}] {self.count}/{self.total} {self.unit} "
            f"{elapsed:6.1f}s elapsed, ETA {eta:5.1f}s {note}"
        )
        end = "\r" if self._tty and self.count < self.total else "\n"
        self.stream.write(line + end)
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._tty and self.count < self.total:
            self.stream.write("\n")
