"""The documentation site covers the package: every public name, every subcommand and flag.

Cheap checks on the sources of the site, without building it (``.ci/run`` builds it in strict
mode, which also fails on a broken link, an unresolved reference or a failing notebook):

- every name in ``ride_jax.__all__`` has exactly one ``::: ride_jax.NAME`` entry on an API page,
  and every entry names a public name;
- the command-line page is generated from ``ride_jax._app.cli.build_parser()`` and lists every
  subcommand and, in that subcommand's section, every flag (read from the parser here);
- every page in the navigation exists, and every API page is in it.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
from collections import Counter
from pathlib import Path

import pytest

import ride_jax
from ride_jax._app.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
API = DOCS / "reference" / "api"
CONFIG = (ROOT / "mkdocs.yml").read_text()


def _api_entries() -> Counter:
    return Counter(
        (match.group(1), page.name)
        for page in sorted(API.glob("*.md"))
        for match in re.finditer(r"^::: ride_jax\.(\w+)\s*$", page.read_text(), flags=re.M)
    )


def _nav() -> list[str]:
    return re.findall(r"^\s*-\s+(?:[^:\n]+:\s+)?(\S+\.(?:md|ipynb))\s*$", CONFIG, flags=re.M)


def _hooks():
    spec = importlib.util.spec_from_file_location("ride_jax_docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_public_name_has_one_api_entry():
    entries = _api_entries()
    names = Counter(name for name, _ in entries.elements())
    missing = sorted(set(ride_jax.__all__) - set(names))
    # Suggest the page that already documents the names of the same module.
    module_page = {ride_jax._PUBLIC[n][0]: page for n, page in entries if n in ride_jax._PUBLIC}
    where = {name: module_page.get(ride_jax._PUBLIC[name][0], "a new page") for name in missing}
    assert not missing, f"no '::: ride_jax.NAME' entry in docs/reference/api/ for {where}"
    unknown = sorted(set(names) - set(ride_jax.__all__))
    assert not unknown, f"API entries for names not in ride_jax.__all__: {unknown}"
    twice = sorted(name for name, n in names.items() if n > 1)
    assert not twice, f"documented more than once: {twice}"


def test_every_page_in_the_nav_exists_and_every_api_page_is_in_it():
    nav = _nav()
    for page in nav:
        path = ROOT / page if page.startswith("notebooks/") else DOCS / page
        assert path.is_file(), f"mkdocs.yml names {page}, which does not exist"
    for page in API.glob("*.md"):
        assert str(page.relative_to(DOCS)) in nav, f"{page.name} is not in mkdocs.yml's nav"
    notebooks = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert sorted(Path(p).name for p in nav if p.endswith(".ipynb")) == notebooks


def test_the_cli_page_is_generated_from_the_parser():
    hooks = _hooks()
    assert re.search(r"^hooks:\s*\n\s*-\s*docs/hooks\.py\s*$", CONFIG, flags=re.M)
    assert hooks.MARKER in (DOCS / "reference" / "cli.md").read_text()
    page = hooks.cli_markdown()
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sections = re.split(r"^## ", page, flags=re.M)[1:]
    titles = [section.splitlines()[0] for section in sections]
    assert [t.split(" {#")[0] for t in titles] == [f"ride-jax {n}" for n in sub.choices]
    for section, (name, subparser) in zip(sections, sub.choices.items(), strict=True):
        flags = [s for a in subparser._actions for s in a.option_strings]
        assert "--help" in flags and len(flags) > 2, name
        for flag in flags:
            assert f"`{flag}`" in section, f"{flag} of ride-jax {name} is not on the CLI page"
        for action in subparser._actions:  # the choices a flag takes are listed with it
            for choice in action.choices or ():
                assert f"`{choice}`" in section, (name, action.dest, choice)


def test_cli_page_escapes_markdown():
    # Help text with <channel> or a | must not become HTML or a new table column.
    parser = argparse.ArgumentParser(prog="ride-jax")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("x", help="a command")
    p.add_argument("--metrics", help="<channel>_rms | *peak*", default="a|b")
    lines = _hooks().cli_markdown(parser).splitlines()
    row = next(line for line in lines if line.startswith("| `--metrics`"))
    assert "&lt;channel&gt;_rms \\| \\*peak\\*" in row and "a\\|b" in row
    assert row.count(" | ") == 3  # four cells


def test_griffe_finds_every_public_name():
    """What mkdocstrings renders: each name resolves, each function and class has a docstring."""
    griffe = pytest.importorskip("griffe")  # in the docs extra, not the test extra
    package = griffe.load("ride_jax", search_paths=[str(ROOT)], resolve_aliases=True)
    for name in ride_jax.__all__:
        obj = package[name]  # raises if the name cannot be found statically
        target = obj.final_target if obj.is_alias else obj
        if target.is_function or target.is_class:
            assert target.docstring is not None and target.docstring.value.strip(), name
