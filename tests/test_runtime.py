"""The command line's runtime: ``--help`` without jax, and a persistent compilation cache.

Each check runs the command line in a fresh interpreter (the cache and the imported modules are
per process), with its own cache folder, so the suite never writes to the user's cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import ride_jax as rj
from ride_jax._app import cache as _cache
from ride_jax._app.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent

# Runs ``main(argv)`` and prints, as the last stdout line, what jax's persistent cache did
# (jax.monitoring events: public API, the same names in jax 0.9 and 0.12).
_RUN = textwrap.dedent(
    """
    import json, sys
    import jax.monitoring
    events = {"hits": 0, "misses": 0}
    def listen(name, **kwargs):
        if name == "/jax/compilation_cache/cache_hits":
            events["hits"] += 1
        elif name == "/jax/compilation_cache/cache_misses":
            events["misses"] += 1
    jax.monitoring.register_event_listener(listen)
    from ride_jax._app.cli import main
    status = main(sys.argv[1:])
    print(json.dumps(dict(events, status=status)))
    """
)


def _env(tmp_path: Path, cache: str | None) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["JAX_PLATFORMS"] = "cpu"
    # Where the platform default would go: the test checks nothing appears there.
    env["HOME"] = str(tmp_path / "home")
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env.pop("RIDE_JAX_CACHE_DIR", None)
    if cache is not None:
        env["RIDE_JAX_CACHE_DIR"] = cache
    return env


def _files(folder: Path) -> dict[str, int]:
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): p.stat().st_size for p in folder.rglob("*") if p.is_file()}


def _run(argv: list[str], env: dict[str, str]) -> tuple[dict, str]:
    run = subprocess.run(
        [sys.executable, "-c", _RUN, *argv], env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-3000:]
    *out, events = run.stdout.strip().splitlines()
    return json.loads(events), "\n".join(out)


def test_help_of_every_command_imports_no_jax():
    commands = sorted(build_parser()._subparsers._group_actions[0].choices)
    assert {"modes", "comfort", "optimise", "sweep", "simulate"} <= set(commands)
    code = textwrap.dedent(
        f"""
        import contextlib, io, json, sys
        from ride_jax._app.cli import main
        codes = []
        for argv in [["--help"]] + [[c, "--help"] for c in {commands!r}]:
            with contextlib.redirect_stdout(io.StringIO()) as out:
                try:
                    main(argv)
                except SystemExit as stop:
                    codes.append((stop.code, "usage: ride-jax" in out.getvalue()))
        heavy = [m for m in ("jax", "jaxlib", "numpy", "scipy", "matplotlib", "optax")
                 if m in sys.modules]
        print(json.dumps(dict(codes=codes, heavy=heavy)))
        """
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["codes"] == [[0, True]] * (len(commands) + 1)
    assert result["heavy"] == []


def test_public_names_all_resolve():
    # The lazy exports (__init__.pyi) name real objects; none is missing or misspelt.
    assert len(rj.__all__) > 50 and "enable_compilation_cache" in rj.__all__
    for name in rj.__all__:
        assert getattr(rj, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        rj.not_a_name  # noqa: B018


def test_repeated_command_loads_its_programs_from_the_cache(tmp_path):
    cache = tmp_path / "cache"
    env = _env(tmp_path, str(cache))
    first, out1 = _run(["comfort", "--json"], env)
    entries = _files(cache)
    assert first["status"] == 0 and first["misses"] > 0 and len(entries) > 0
    second, out2 = _run(["comfort", "--json"], env)
    # Everything the second run needs was compiled by the first: all hits, nothing written.
    # (The first run has a few hits too: the same program built twice in one process. The
    # second may need fewer programs: it loads the traced comfort program, exported_call.)
    assert second["misses"] == 0 and 0 < second["hits"] <= first["hits"] + first["misses"]
    assert _files(cache) == entries
    assert json.loads(out2) == json.loads(out1)  # the cached programs give the same numbers
    # Neither run wrote to the platform default folder.
    assert not (tmp_path / "xdg").exists() and not (tmp_path / "home").exists()


_COUNT_COMPILES = """
import jax
jax.config.update("jax_enable_x64", True)
compiled = []
def listen(name, secs, **kwargs):
    if name == "/jax/core/compile/backend_compile_duration":
        compiled.append(name)
jax.monitoring.register_event_duration_secs_listener(listen)
"""


def _run_counting_compiles(body: str) -> list[str]:
    """The printed words of ``body`` run in a fresh interpreter whose ``compiled`` list grows by
    one at every XLA compile (programs compiled earlier in this process would hide one)."""
    script = _COUNT_COMPILES + textwrap.dedent(body)
    env = dict(os.environ, PYTHONPATH=str(ROOT), RIDE_JAX_CACHE_DIR="")
    run = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return run.stdout.split()


def test_a_concrete_vehicle_compiles_no_program_and_its_model_one():
    # A vehicle from Python numbers is numpy checks and device transfers: no XLA program
    # (jnp.asarray of a numpy array compiles a "stage" program per shape on jax 0.12). Its model
    # is one program (the jit of assemble, not ~130 one-operation programs), compiled once per
    # vehicle structure: another design of the same structure compiles nothing.
    words = _run_counting_compiles(
        """
        import ride_jax as rj
        vehicle = rj.paper_vehicle().replace(k_susp=[15e3, 15.5e3, 16e3, 16.5e3], c_seat=480.0)
        rear = rj.Occupant(name="rear", x=-0.9, y=0.35, body="boileau-rakheja", k_seat=2.0e4)
        with_rear = vehicle.replace(occupants=(rear,))
        counts = [len(compiled)]
        model = rj.assemble(vehicle)
        counts.append(len(compiled))
        rj.assemble(vehicle.replace(c_seat=500.0, m_sprung=900.0))
        rj.assemble(with_rear)
        rj.assemble(with_rear.replace(k_seat=2.2e3))
        counts.append(len(compiled))
        print(*counts, model.matrices.M.dtype, type(model.matrices.K).__module__)
        """
    )
    before, one, two, dtype, module = words
    assert (before, one, two, dtype) == ("0", "1", "2", "float64") and module.startswith("jax")


def test_empty_cache_variable_switches_the_cache_off(tmp_path):
    env = _env(tmp_path, "")
    events, _ = _run(["modes"], env)
    assert events["status"] == 0 and events["hits"] == 0 and events["misses"] == 0
    assert not (tmp_path / "xdg").exists() and not (tmp_path / "home").exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("platform", "variables", "expected"),
    [
        ("linux", {"XDG_CACHE_HOME": "/x/cache"}, "/x/cache/ride_jax/jax"),
        ("linux", {"XDG_CACHE_HOME": "relative/ignored"}, "~/.cache/ride_jax/jax"),
        ("linux", {}, "~/.cache/ride_jax/jax"),
        ("darwin", {"XDG_CACHE_HOME": "/x/cache"}, "~/Library/Caches/ride_jax/jax"),
        ("win32", {"LOCALAPPDATA": "/w/Local"}, "/w/Local/ride_jax/jax"),
        ("linux", {"RIDE_JAX_CACHE_DIR": "/mine"}, "/mine"),
        ("darwin", {"RIDE_JAX_CACHE_DIR": ""}, None),
    ],
)
def test_cache_folder_per_platform(monkeypatch, platform, variables, expected):
    for name in ("XDG_CACHE_HOME", "LOCALAPPDATA", "RIDE_JAX_CACHE_DIR"):
        monkeypatch.delenv(name, raising=False)
    for name, value in variables.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setattr(sys, "platform", platform)
    folder = _cache.compilation_cache_dir()
    if expected is None:
        assert folder is None
    else:
        assert folder == Path(expected).expanduser()


def test_unwritable_cache_folder_is_skipped(tmp_path, monkeypatch):
    # A cache that cannot be created must not stop the command: it compiles afresh instead.
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert rj.enable_compilation_cache(blocker / "cache") is None


# Calls ``exported_call`` on a program with an ``eigh`` (a LAPACK kernel) and a ride_jax dataclass
# in its output, with the cache in argv[1] and the fingerprint argv[2]; prints how many times the
# Python function was traced, the eigenvalues and the dataclass's fields.
_EXPORT = textwrap.dedent(
    """
    import functools, json, sys
    import jax, jax.numpy as jnp
    jax.config.update("jax_enable_x64", True)
    import ride_jax as rj
    from ride_jax._app import cache as _cache
    traced = []

    @functools.partial(jax.jit, static_argnames=("power",))
    def program(a, shift, road, *, power):
        traced.append(1)  # Python runs only while jax traces
        w = jnp.linalg.eigh(a + shift * jnp.eye(3))[0] ** power
        m = rj.RideMetrics(*(w[i] for i in range(3)), w, w, w)
        return {"w": w, "metrics": m, "g": road.gd_n0 * road.n_max}

    rj.enable_compilation_cache(sys.argv[1])
    a = jnp.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]])
    # An argument class with static fields and checks of its own (the road) goes in as leaves.
    road = rj.iso8608_road("D", tracks="coherent")
    args = (a, 0.5, road)
    out = _cache.exported_call(program, args, {"power": 2}, fingerprint=sys.argv[2])
    again = _cache.exported_call(program, args, {"power": 2}, fingerprint=sys.argv[2])
    assert isinstance(out["metrics"], rj.RideMetrics) and again["w"].tolist() == out["w"].tolist()
    assert float(out["g"]) == road.gd_n0 * road.n_max
    print(json.dumps({"traced": len(traced), "w": out["w"].tolist(),
                      "seat_aw": float(out["metrics"].seat_aw)}))
    """
)


def _export_run(cache: Path, fingerprint: str) -> dict:
    run = subprocess.run(
        [sys.executable, "-c", _EXPORT, str(cache), fingerprint],
        env=_env(cache.parent, None),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, (run.returncode, run.stderr[-3000:])
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_exported_program_is_traced_once_per_machine(tmp_path):
    # The optimiser keeps its traced program in <cache>/exported
    # (ride_jax._app.cache.exported_call):
    # a fresh process loads it instead of tracing, and gets the same numbers as a direct
    # computation. A fresh process is also where jaxlib < 0.12 crashed calling a deserialised
    # LAPACK kernel (jax-ml/jax#29610): this runs one.
    a = np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]]) + 0.5 * np.eye(3)
    expected = np.linalg.eigvalsh(a) ** 2
    cache = tmp_path / "cache"
    first = _export_run(cache, "one")
    files = sorted((cache / "exported").iterdir())
    assert first["traced"] == 1 and len(files) == 1
    second = _export_run(cache, "one")
    assert second["traced"] == 0  # loaded, not traced
    for run in (first, second):
        np.testing.assert_allclose(run["w"], expected, rtol=1e-13)
        assert run["seat_aw"] == run["w"][0]
    # Another fingerprint is another program; a damaged file is traced and written again.
    assert _export_run(cache, "two")["traced"] == 1
    assert len(list((cache / "exported").iterdir())) == 2
    files[0].write_bytes(files[0].read_bytes()[:100])
    third = _export_run(cache, "one")
    assert third["traced"] == 1 and third["w"] == first["w"]
    assert _export_run(cache, "one")["traced"] == 0


def test_exported_programs_unused_for_a_month_are_deleted(tmp_path):
    # Every ride_jax, jax or jaxlib version traces its programs under new keys: writing one
    # deletes the files not used (written or loaded) for MAX_AGE_DAYS, and loading one renews it.
    cache = tmp_path / "cache"
    _export_run(cache, "one")
    (used,) = (cache / "exported").iterdir()
    stale, recent = cache / "exported" / "stale.jax", cache / "exported" / "recent.jax"
    stale.write_bytes(b"old")
    recent.write_bytes(b"new")
    month = _cache.MAX_AGE_DAYS * 86400
    now = time.time()
    for path, age in ((used, month + 3600), (stale, month + 3600), (recent, month - 3600)):
        os.utime(path, (now - age, now - age))
    assert _export_run(cache, "one")["traced"] == 0  # loaded: renewed
    assert stale.exists()  # nothing written yet, nothing deleted
    assert _export_run(cache, "two")["traced"] == 1  # written: the unused are deleted
    left = {p.name for p in (cache / "exported").iterdir()}
    assert "stale.jax" not in left and {used.name, "recent.jax"} < left and len(left) == 3


def test_exported_call_without_the_cache_is_a_plain_call(tmp_path):
    run = subprocess.run(
        [
            sys.executable,
            "-c",
            _EXPORT.replace("rj.enable_compilation_cache(sys.argv[1])", ""),
            str(tmp_path / "cache"),
            "one",
        ],
        env=_env(tmp_path, None),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert json.loads(run.stdout.strip().splitlines()[-1])["traced"] == 1
    assert not (tmp_path / "cache").exists()


@pytest.mark.parametrize("cached", [True, False])
def test_exported_call_compiles_concrete_arguments_with_its_options(tmp_path, cached):
    # XLA refuses an option it does not know: so the options reach the compile of concrete
    # arguments, with the cache on (the exported program) and off (the plain program), and
    # under a transformation the enclosing program's options hold instead.
    import jax

    program = jax.jit(lambda x, *, k: x * k, static_argnames=("k",))
    x = np.arange(3.0)
    call = lambda x, **options: _cache.exported_call(  # noqa: E731
        program, (x,), {"k": 2.0}, fingerprint=["options test", cached], **options
    )
    before = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", str(tmp_path) if cached else None)
    try:
        with pytest.raises(Exception, match="xla_no_such_option"):
            call(x, compiler_options={"xla_no_such_option": 1})
        np.testing.assert_array_equal(call(x, compiler_options=_cache.ONE_DESIGN_OPTIONS), 2 * x)
        traced = jax.jit(lambda x: call(x, compiler_options={"xla_no_such_option": 1}))
        np.testing.assert_array_equal(traced(x), 2 * x)
    finally:
        jax.config.update("jax_compilation_cache_dir", before)
    assert (tmp_path / "exported").exists() == cached


def test_batched_lapack_kernels_finish_and_agree_with_numpy():
    # jaxlib 0.10.0-0.11.0 wedged in the parallel batch map of CPU LAPACK kernels once a batch
    # passed ~64 (jax-ml/jax#36927; `optimise --starts 256` hung). The pin excludes them; this
    # runs the same kernels (eigh, and eig as `modes` uses it) on 1024 matrices, in a subprocess
    # so that a hang fails after its timeout, and checks the eigenvalues against numpy.
    code = textwrap.dedent(
        """
        import json
        import jax
        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp
        import numpy as np
        rng = np.random.default_rng(0)
        a = rng.standard_normal((1024, 10, 10))
        spd = a @ a.transpose(0, 2, 1) + 10 * np.eye(10)
        w_h = jax.jit(jax.vmap(jnp.linalg.eigvalsh))(spd)
        w_e = jax.jit(jax.vmap(lambda m: jnp.linalg.eig(m)[0]))(a)
        ref_h = np.linalg.eigvalsh(spd)
        ref_e = np.linalg.eigvals(a)
        err_h = float(np.max(np.abs(np.asarray(w_h) - ref_h) / np.abs(ref_h)))
        # each of numpy's eigenvalues has a match among jax's (order is not defined)
        gap = np.abs(np.asarray(w_e)[:, :, None] - ref_e[:, None, :])
        err_e = float(np.max(np.maximum(gap.min(axis=1).max(axis=1), gap.min(axis=2).max(axis=1))))
        print(json.dumps(dict(err_h=err_h, err_e=err_e)))
        """
    )
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    run = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(run.stdout.strip().splitlines()[-1])
    assert result["err_h"] < 1e-12
    assert result["err_e"] < 1e-8  # eigenvalues of random non-symmetric 10 x 10 matrices


@pytest.mark.parametrize("inherited", [None, "--xla_force_host_platform_device_count=2"])
def test_import_sets_the_xla_cpu_option_on_jaxlib_0_9_only(monkeypatch, inherited):
    """openxla/xla#41173 (ride_jax/_xla_cpu.py): on jaxlib 0.9 the tiled fusion emitter is off,
    other flags are kept; other jaxlibs (which have no such flag) get nothing."""
    from importlib.metadata import version

    from ride_jax._app import xla_cpu as _xla_cpu

    if inherited is None:
        monkeypatch.delenv("XLA_FLAGS", raising=False)
    else:
        monkeypatch.setenv("XLA_FLAGS", inherited)
    _xla_cpu.set_xla_cpu_flags()
    flags = os.environ.get("XLA_FLAGS", "").split()
    kept = [] if inherited is None else [inherited]
    on_0_9 = version("jaxlib").split(".")[:2] == ["0", "9"]
    assert flags == kept + (["--xla_cpu_use_fusion_emitters=false"] if on_0_9 else [])
    _xla_cpu.set_xla_cpu_flags()  # twice: not added again
    assert os.environ.get("XLA_FLAGS", "").split() == flags


def test_an_xla_flags_naming_the_fusion_emitter_option_is_left_alone(monkeypatch):
    from ride_jax._app import xla_cpu as _xla_cpu

    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=true")
    _xla_cpu.set_xla_cpu_flags()
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_use_fusion_emitters=true"


def test_the_solve_s_structure_is_one_program_a_layout_even_under_a_trace():
    # The stationary response reads the sparsity of a layout from a generic car's matrices, once
    # per layout and process, often while a caller is being traced. That assembly is one
    # compiled program: under jax.ensure_compile_time_eval it had run one operation at a time,
    # ~70 programs and 3.8 s before a process's first stationary response (issue 41's
    # note).
    words = _run_counting_compiles(
        """
        import ride_jax as rj
        from ride_jax._model.assembly import layout
        from ride_jax._response.frequency import _structure
        counts = [len(compiled)]
        _structure(layout(rj.paper_vehicle()))
        counts.append(len(compiled))
        passenger = rj.paper_vehicle().replace(occupants=(rj.Occupant(name="p", x=0.1, y=-0.4),))
        jax.jit(lambda x: (_structure(layout(passenger)), x)[1]).lower(1.0)
        counts.append(len(compiled))
        print(*counts)
        """
    )
    assert words == ["0", "1", "2"]
