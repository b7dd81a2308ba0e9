"""A griffe extension: the docstrings' Sphinx roles as links in the API reference.

ride_jax's docstrings cross-reference with Sphinx roles (``:func:`stationary_rms```,
``:class:`~ride_jax.Model```), which Markdown would print literally. This turns a role whose
target is a public name of ride_jax (``ride_jax.__all__``) into a link to its entry, and any other
target (a private helper, a member) into plain code, so that a strict build never meets a
reference it cannot resolve.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import griffe

_STUB = Path(__file__).resolve().parent.parent / "ride_jax" / "__init__.pyi"
_ROLE = re.compile(r":(?:func|class|data|meth|attr|mod|obj|exc|const):`(~?)([^`]+)`")


def _public() -> set[str]:
    tree = ast.parse(_STUB.read_text(encoding="utf-8"))
    return {
        alias.asname or alias.name
        for node in tree.body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }


def _without_module(path: str) -> str:
    """The name a dotted path reaches, without the private modules on the way:
    ``_road.roads.EventRoad`` -> ``EventRoad``, ``_checks.as_jax_arrays`` -> ``as_jax_arrays``,
    ``Model.layout`` unchanged."""
    parts = path.split(".")
    folder = _STUB.parent
    while len(parts) > 1 and (
        (folder / parts[0]).is_dir() or (folder / f"{parts[0]}.py").is_file()
    ):
        folder = folder / parts.pop(0)
    return ".".join(parts)


class SphinxRoles(griffe.Extension):
    """Rewrite ``:role:`target``` in every docstring before it is parsed."""

    def __init__(self) -> None:
        super().__init__()
        self.public = _public()

    def _replace(self, match: re.Match) -> str:
        target = match.group(2).strip().removesuffix("()")
        path = target.removeprefix("ride_jax.")
        short = _without_module(path)
        if short in self.public:
            shown = short.rsplit(".", 1)[-1] if match.group(1) else short
            return f"[`{shown}`][ride_jax.{short}]"
        # A private name keeps its module, so the reader can find it.
        return f"`{path.rsplit('.', 1)[-1] if match.group(1) else path}`"

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None and ":" in obj.docstring.value:
            obj.docstring.value = _ROLE.sub(self._replace, obj.docstring.value)
