"""The documented several-hosts example runs as written, as two local processes.

The example (docs/guides/sweeps.md, "Scaling a sweep to GPUs or several hosts") is taken from the
page itself, with only its sizes made small, and started twice on this machine: ``jax.distributed``
with the coordinator on 127.0.0.1 (a free port), two CPU devices per process (four global devices),
CPU collectives (gloo, jax's default). The table process 0 writes must equal a run of the same
example as one process on one device to 1e-12 (the labelled mode frequencies as each design's
set: see the test). The two processes run twice: as written (each device's 2 rows of a chunk in
one ``vmap``, as any sweep with at most ``_batch.SUB_CHUNK`` rows a device), and with
``SUB_CHUNK = 1`` (the ``shard_map`` of ``lax.map`` sub-chunks that a large sweep runs). Everything
is bounded by subprocess timeouts.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
GUIDE = ROOT / "docs" / "guides" / "sweeps.md"
N_DESIGNS = 37  # not a multiple of the chunk or the device count: the last chunk is padded
# The guide's sizes -> small ones (each must be found exactly once: the test follows the guide).
SMALL = ((r"\b100_000\b", str(N_DESIGNS)), (r"chunk=2048\b", "chunk=8"))
TIMEOUT_S = 300


def _example() -> str:
    text = GUIDE.read_text()
    start = text.index("## Scaling a sweep to GPUs or several hosts")
    code = re.search(r"^```python\n(.*?)^```", text[start:], flags=re.S | re.M).group(1)
    assert "jax.distributed.initialize" in code
    for pattern, small in SMALL:
        code, count = re.subn(pattern, small, code)
        assert count == 1, pattern
    return code


def _free_port() -> int:
    # The coordinator listens on every interface ([::]:port), not only on 127.0.0.1.
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def _env(num_hosts: int, host_id: int, port: int, devices: int) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["JAX_PLATFORMS"] = "cpu"
    env["XLA_FLAGS"] = (
        env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={devices}"
    ).strip()
    env["RIDE_JAX_CACHE_DIR"] = ""  # the library does not use it; keep the user's cache untouched
    env.update(COORDINATOR=f"127.0.0.1:{port}", NUM_HOSTS=str(num_hosts), HOST_ID=str(host_id))
    return env


def _run_hosts(code: str, folders: list[Path], devices: int) -> list[str]:
    """Start one process per folder, wait for all (bounded), return their stdouts.

    The port is free when chosen but another process (a test in the other pytest-xdist worker,
    a notebook kernel) may take it before the coordinator binds it: then process 0 fails at once
    with "Failed to start RPC server" and the run is repeated on a new port (three tries).
    """
    for attempt in range(3):
        port = _free_port()
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", code],
                cwd=folder,
                env=_env(len(folders), i, port, devices),
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            for i, folder in enumerate(folders)
        ]
        outputs = []
        try:
            for proc in procs:
                out, err = proc.communicate(timeout=TIMEOUT_S)
                if proc.returncode != 0 and "Failed to start RPC server" in err and attempt < 2:
                    break  # the port was taken: try again on another
                assert proc.returncode == 0, err[-3000:]
                outputs.append(out)
            else:
                return outputs
        finally:
            for proc in procs:  # a process whose partner failed waits for it: stop it
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
    raise AssertionError("unreachable")


def _sub_chunked(code: str) -> str:
    """The example with each device's rows of a chunk in ``lax.map`` sub-chunks of one design
    (``_batch.SUB_CHUNK``): the ``shard_map`` program a large sweep runs, on 2 rows a device."""
    line = "import ride_jax as rj\n"
    assert code.count(line) == 1
    patch = "import ride_jax._design.batch\nrj._design.batch.SUB_CHUNK = 1\n"
    return code.replace(line, line + patch)


def test_readme_several_hosts_example_as_two_processes_equals_one(tmp_path):
    code = _example()
    hosts = [tmp_path / "host0", tmp_path / "host1"]
    sub_hosts = [tmp_path / "sub0", tmp_path / "sub1"]
    single = tmp_path / "single"
    for folder in (*hosts, *sub_hosts, single):
        folder.mkdir()

    for program, folders in ((code, hosts), (_sub_chunked(code), sub_hosts)):
        outputs = _run_hosts(program, folders, devices=2)
        # Every process gets the whole table back; only process 0 writes the file.
        for i, out in enumerate(outputs):
            assert out.split()[-3:] == [str(i), str(N_DESIGNS), "designs"], out
        assert (folders[0] / "sweep.npz").exists() and not (folders[1] / "sweep.npz").exists()

    (out,) = _run_hosts(code, [single], devices=1)
    assert out.split()[-3:] == ["0", str(N_DESIGNS), "designs"], out

    for folder in (hosts[0], sub_hosts[0]):
        _assert_tables_agree(folder / "sweep.npz", single / "sweep.npz")


def _assert_tables_agree(path_a: Path, path_b: Path) -> None:
    with np.load(path_a) as a, np.load(path_b) as b:
        assert sorted(a.files) == sorted(b.files) and "seat_aw" in a.files
        assert np.all(np.isfinite(b["seat_aw"]))
        # The labelled mode frequencies: a design's set of frequencies must agree. Their labels
        # may not: two nearly degenerate modes (the wheel hops of a random design, hundredths
        # of a hertz apart) share their kinetic energy almost equally between two wheels, and
        # round-off of another batch split can swap which mode is labelled which wheel.
        freqs = [name for name in b.files if name.startswith("f_") and name.endswith("_hz")]
        assert len(freqs) == 10, b.files
        row_sets = [np.sort(np.stack([t[n] for n in freqs], axis=1), axis=1) for t in (a, b)]
        np.testing.assert_allclose(*row_sets, rtol=1e-12, atol=0)
        for name in sorted(set(b.files) - set(freqs)):
            x, y = a[name], b[name]
            assert x.shape == y.shape and x.shape[0] == N_DESIGNS, name
            if np.issubdtype(y.dtype, np.floating):
                np.testing.assert_allclose(x, y, rtol=1e-12, atol=0, err_msg=name)
            else:
                np.testing.assert_array_equal(x, y, err_msg=name)
