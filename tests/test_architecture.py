"""The package's layers (docs/architecture.md): each subpackage imports only those below it, none
imports the command-line layer, and importing ride_jax changes no process-wide setting."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "ride_jax"

# Lowest first, as docs/architecture.md draws them; the loose modules are below every layer.
LAYERS = ("_comfort", "_vehicle", "_road", "_model", "_response", "_design", "_app")
LOOSE = ("_checks", "_io", "_programs")


def _imports() -> dict[str, set[str]]:
    """{importing top-level unit: top-level units it imports}, function-local imports included."""
    found: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        unit = parts[0]
        depth = len(parts) - 1  # folders between ride_jax and the module
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level:
                above = node.level - 1  # how many folders up from the module's own
                base = list(parts[: depth - above]) if above <= depth else None
                assert base is not None, f"{path}: import above the package"
                target = base + (node.module.split(".") if node.module else [])
                names = [a.name for a in node.names] if not target else [target[0]]
                for name in names:
                    found.setdefault(unit, set()).add(name)
            elif isinstance(node, ast.ImportFrom | ast.Import):
                modules = (
                    [node.module]
                    if isinstance(node, ast.ImportFrom)
                    else [a.name for a in node.names]
                )
                for module in modules:
                    if module and module.startswith("ride_jax."):
                        found.setdefault(unit, set()).add(module.split(".")[1])
    return found


def test_the_file_list_reads_as_the_layers():
    subpackages = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
    loose = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__"))
    assert subpackages == sorted(LAYERS)
    assert loose == sorted(LOOSE)
    for layer in LAYERS:  # each says what it holds
        doc = ast.get_docstring(ast.parse((PACKAGE / layer / "__init__.py").read_text()))
        assert doc and len(doc) > 40, layer


def test_each_layer_imports_only_those_below_it():
    rank = {name: i for i, name in enumerate(LAYERS)} | {name: -1 for name in LOOSE}
    wrong = []
    for unit, targets in _imports().items():
        if unit in ("__init__", "__main__"):
            continue
        for target in targets:
            if target in rank and rank[target] > rank[unit]:
                wrong.append(f"{unit} -> {target}")
    assert not wrong, wrong


def test_import_and_a_first_call_leave_xla_flags_and_jax_config_alone():
    code = (
        "import os, json\n"
        "before = os.environ.get('XLA_FLAGS')\n"
        "import ride_jax as rj\n"
        "import jax\n"
        "x64 = jax.config.jax_enable_x64\n"
        "rj.modes(rj.paper_vehicle())\n"
        "print(json.dumps([before, os.environ.get('XLA_FLAGS'), x64, jax.config.jax_enable_x64,"
        " jax.config.jax_compilation_cache_dir]))\n"
    )
    for flags in (None, "--xla_cpu_enable_fast_math=false"):
        env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_ENABLE_X64")}
        if flags is not None:
            env["XLA_FLAGS"] = flags
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
        )
        assert out.returncode == 0, out.stderr[-2000:]
        before, after, x64_before, x64_after, cache = json.loads(out.stdout.splitlines()[-1])
        assert before == flags and after == flags
        assert x64_before is False and x64_after is False
        assert cache is None
