"""``ride-jax`` in a child process, for the tests that need a real one: its environment, and a
signal sent to it mid-run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def command_env(**extra: str) -> dict[str, str]:
    """This process's environment for a child ``ride-jax``: the checkout on ``PYTHONPATH``,
    matplotlib's Agg backend, no inherited ``TF_CPP_MIN_LOG_LEVEL`` (jax sets it on import),
    and ``extra``."""
    env = dict(os.environ)
    env.update(PYTHONPATH=str(REPO), MPLBACKEND="Agg", **extra)
    env.pop("TF_CPP_MIN_LOG_LEVEL", None)
    return env


def ride_jax(*argv: str) -> list[str]:
    """The command line of ``ride-jax argv`` in this interpreter."""
    return [sys.executable, "-m", "ride_jax", *argv]


def signal_mid_run(
    argv, cwd, *, sig=signal.SIGINT, after_text=None, after_s=None, timeout=300
) -> tuple[int, str]:
    """Start ``ride-jax argv`` without a cache (it compiles, so there is time to land), wait
    until its stderr shows ``after_text`` (if given), then ``after_s`` s more (if given: the
    process must still run), send ``sig``; return (status, stderr)."""
    proc = subprocess.Popen(
        ride_jax(*argv),
        cwd=cwd,
        env=command_env(RIDE_JAX_CACHE_DIR=""),
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
    )
    err = b""
    try:
        if after_text is not None:
            os.set_blocking(proc.stderr.fileno(), False)
            deadline = time.monotonic() + timeout
            while after_text.encode() not in err:
                assert proc.poll() is None, err.decode()
                assert time.monotonic() < deadline
                err += proc.stderr.read() or b""
                time.sleep(0.05)
            os.set_blocking(proc.stderr.fileno(), True)
        if after_s is not None:
            time.sleep(after_s)
            assert proc.poll() is None
        proc.send_signal(sig)
        _, rest = proc.communicate(timeout=60)
        err += rest
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err.decode()
