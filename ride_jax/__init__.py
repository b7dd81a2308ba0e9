"""ride_jax: vehicle ride comfort in JAX.

A 10-degree-of-freedom full-car model with a seated driver (the validation paper in
``shared/paper/``), as pure, jit-able, vmappable and differentiable functions of its parameters.

The public names are listed in ``__init__.pyi``; each is imported from its module on first use,
so ``import ride_jax`` (and ``ride-jax --help``) does not pay for importing jax. Importing it
changes no setting: no environment variable, no jax configuration.
"""

import ast
import importlib
import importlib.metadata
from pathlib import Path


def _public_names() -> dict[str, tuple[str, str]]:
    """``{public name: (module, name in module)}`` from the ``from ._m import x as x`` lines."""
    tree = ast.parse((Path(__file__).with_name("__init__.pyi")).read_text(encoding="utf-8"))
    return {
        alias.asname or alias.name: ("." + node.module, alias.name)
        for node in tree.body
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module
        for alias in node.names
    }


_PUBLIC = _public_names()
__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        module, attr = _PUBLIC[name]
        value = getattr(importlib.import_module(module, __name__), attr)
    elif name.startswith("_") and not name.startswith("__"):
        # A private module (``ride_jax._design.optimise``), as attribute access found it before.
        try:
            value = importlib.import_module("." + name, __name__)
        except ModuleNotFoundError:
            raise AttributeError(f"module 'ride_jax' has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module 'ride_jax' has no attribute {name!r}")
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


try:
    __version__ = importlib.metadata.version("ride-jax")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0"
