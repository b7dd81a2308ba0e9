"""MkDocs hooks of the ride_jax site (``hooks:`` in mkdocs.yml).

- The command-line reference is generated from ``ride_jax._app.cli.build_parser()`` wherever a page
  holds the marker ``<!-- ride-jax-cli -->``, so it cannot drift from the parser.
- The notebooks live in ``notebooks/`` at the repository root (the test suite runs them there);
  they join the site as ``notebooks/NAME.ipynb`` and mkdocs-jupyter executes them at the small
  sizes the test suite uses (``RIDE_JAX_NOTEBOOK_SMALL=1``).

``cli_markdown()`` is importable without MkDocs (tests/test_docs.py checks it against the parser).
"""

from __future__ import annotations

import argparse
import html
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARKER = "<!-- ride-jax-cli -->"


def _parser() -> argparse.ArgumentParser:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from ride_jax._app.cli import build_parser

    return build_parser()


def _subcommands(parser: argparse.ArgumentParser):
    """``(name, help, subparser)`` in the order the parser defines them."""
    (action,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {choice.dest: choice.help for choice in action._choices_actions}
    return [(name, helps.get(name, ""), sub) for name, sub in action.choices.items()]


def _cell(text: str) -> str:
    """Plain text as one Markdown table cell (no HTML, no emphasis, no column breaks)."""
    return html.escape(" ".join(text.split()), quote=False).replace("|", r"\|").replace("*", r"\*")


def _value(action: argparse.Action) -> str:
    if action.nargs == 0:
        return ""
    if action.choices is not None:
        return "one of " + ", ".join(f"`{c}`" for c in action.choices)
    if action.metavar is not None:
        return f"`{action.metavar}`"
    return f"`{action.dest.upper()}`"


def _default(action: argparse.Action) -> str:
    if action.required:
        return "required"
    if action.nargs == 0 or action.default in (None, argparse.SUPPRESS, []):
        return ""
    return str(action.default)


def _usage(parser: argparse.ArgumentParser) -> str:
    # A fixed width, so the page does not depend on the terminal that built it.
    formatter = argparse.HelpFormatter(parser.prog, width=80, max_help_position=40)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return formatter.format_help().strip()


def _help(action: argparse.Action, parser: argparse.ArgumentParser) -> str:
    if not action.help or action.help == argparse.SUPPRESS:
        return ""
    formatter = parser._get_formatter()
    return formatter._expand_help(action)  # argparse's own %(default)s expansion


def _options_table(parser: argparse.ArgumentParser) -> list[str]:
    lines = ["| option | value | default | what it does |", "|---|---|---|---|"]
    for action in parser._actions:
        if not action.option_strings or action.help == argparse.SUPPRESS:
            continue
        flags = ", ".join(f"`{s}`" for s in action.option_strings)
        if isinstance(action, argparse._AppendAction):
            flags += " (repeatable)"
        value = _value(action)
        lines.append(
            f"| {flags} | {value} | {_cell(_default(action))} | {_cell(_help(action, parser))} |"
        )
    return lines


def cli_markdown(parser: argparse.ArgumentParser | None = None) -> str:
    """The command-line reference: every subcommand, its usage and every option, as Markdown."""
    parser = parser or _parser()
    subcommands = _subcommands(parser)
    out = [
        _cell(parser.description or ""),
        "",
        "```text",
        _usage(parser),
        "```",
        "",
        "| command | what it does |",
        "|---|---|",
    ]
    out += [f"| [`{name}`](#ride-jax-{name}) | {_cell(help_)} |" for name, help_, _ in subcommands]
    for name, help_, sub in subcommands:
        out += [
            "",
            f"## ride-jax {name} {{#ride-jax-{name}}}",
            "",
            _cell(help_[:1].upper() + help_[1:]) + ".",
            "",
            "```text",
            _usage(sub),
            "```",
            "",
            *_options_table(sub),
        ]
    return "\n".join(out) + "\n"


# ---- MkDocs events -------------------------------------------------------------------------


def on_config(config, **kwargs):
    # The notebooks' small sizes (the kernel inherits this environment) and the inline backend.
    os.environ["RIDE_JAX_NOTEBOOK_SMALL"] = "1"
    os.environ.pop("MPLBACKEND", None)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    # The kernel imports ride_jax from this checkout, installed or not.
    path = os.environ.get("PYTHONPATH", "")
    if str(ROOT) not in path.split(os.pathsep):
        os.environ["PYTHONPATH"] = str(ROOT) + (os.pathsep + path if path else "")
    return config


def _on_files(files, config, **kwargs):
    from mkdocs.structure.files import File

    for notebook in sorted((ROOT / "notebooks").glob("*.ipynb")):
        files.append(
            File(
                f"notebooks/{notebook.name}",
                src_dir=str(ROOT),
                dest_dir=config["site_dir"],
                use_directory_urls=config["use_directory_urls"],
            )
        )
    return files


def on_page_markdown(markdown, page, config, files, **kwargs):
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, cli_markdown())
    return markdown


try:  # before mkdocs-jupyter's on_files, which claims the notebooks
    from mkdocs.plugins import event_priority

    on_files = event_priority(100)(_on_files)
except ImportError:  # imported by the tests without MkDocs
    on_files = _on_files
