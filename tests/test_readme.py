"""The commands shown to users work as written: the README's and every documentation page's.

The README keeps the two set-up commands (install + main job, install + tests; the test command is
what ``.ci/run`` runs). The getting-started page's Python quickstart is run in a fresh
interpreter. Every fenced ``bash`` block of the README and of every page in the site's navigation
(``mkdocs.yml``, in its order) except the set-up blocks (their ``pip install`` lines are what
``.ci/run`` runs) is run through bash, line by line, in one empty folder, with the sizes the pages
use for real work made small (``--n``, ``--starts``, ``--duration``) so the test stays cheap.
Output and failing commands belong in ``console`` or ``text`` blocks, which are not run.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
GETTING_STARTED = ROOT / "docs" / "getting-started.md"
# Large sizes in the pages -> small ones for the test (the commands are otherwise unchanged).
SMALL = (
    (r"--n \d+", "--n 48"),
    (r"--starts \d+", "--starts 1"),
    (r"--duration \d+", "--duration 8"),
)
# Commands another test already runs in full with the same options: here only parsed (time).
RUN_ELSEWHERE = {
    "reproduce": "tests/test_cli.py::test_reproduce_json_and_files",
    "fit": "tests/test_fit.py::test_cli_fit_json_vehicle_file_and_plot",  # compiles for ~40 s
}
# Each optimise run compiles the optimiser (tens of seconds): the first one runs (one start), the
# variants after it are parsed only; tests/test_optimise.py runs such options itself.
_PARSE = (
    "python -c 'import shlex, sys; from ride_jax._app.cli import build_parser; "
    "build_parser().parse_args(shlex.split(sys.argv[1])[1:])' "
)


def _pages() -> list[Path]:
    """The README, then the Markdown pages of the site in navigation order."""
    config = (ROOT / "mkdocs.yml").read_text()
    nav = re.findall(r"^\s*-\s+(?:[^:\n]+:\s+)?(\S+\.md)\s*$", config, flags=re.M)
    assert nav, "mkdocs.yml has no nav"
    return [README] + [ROOT / "docs" / page for page in nav]


def _blocks(language: str, text: str | None = None) -> list[str]:
    texts = [text] if text is not None else [p.read_text() for p in _pages()]
    return [
        block
        for t in texts
        for block in re.findall(rf"^```{language}\n(.*?)^```", t, flags=re.S | re.M)
    ]


def _section_block(path: Path, heading: str, language: str) -> str:
    text = path.read_text()
    start = text.index(heading)
    return re.search(rf"^```{language}\n(.*?)^```", text[start:], flags=re.S | re.M).group(1)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    env.setdefault("JAX_PLATFORMS", "cpu")
    return env


def _command_blocks() -> list[str]:
    return [b for b in _blocks("bash") if "pip install" not in b]


def test_readme_has_the_set_up_commands_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    setup = [b for b in _blocks("bash", README.read_text()) if "pip install" in b]
    assert len(setup) == 1
    lines = [ln for ln in setup[0].splitlines() if ln and not ln.startswith("#")]
    assert len(lines) == 2
    assert lines[1] in ci  # the test command is .ci/run's, verbatim
    # The site shows the same two commands (home page, getting started), never a variant.
    for page in (ROOT / "docs" / "index.md", GETTING_STARTED):
        assert setup[0] in _blocks("bash", page.read_text()), page.name
    assert all(b == setup[0] for b in _blocks("bash") if "pip install" in b)


def test_quickstart_runs(tmp_path):
    code = _section_block(GETTING_STARTED, "## A first comfort answer", "python")
    assert 8 <= len([ln for ln in code.splitlines() if ln.strip()]) <= 14
    run = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=_env(), capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    # Table 3 of the paper (MATLAB column) in the printed modes: head 8.0433 Hz, seat 9.4309 Hz.
    assert "8.0433" in run.stdout and "9.4309" in run.stdout, run.stdout


def test_every_readme_command_is_exercised():
    commands = {
        line.split()[1]
        for block in _command_blocks()
        for line in block.splitlines()
        if line.startswith("ride-jax ")
    }
    from ride_jax._app.cli import build_parser

    parser = build_parser()
    subcommands = set(parser._subparsers._group_actions[0].choices)
    assert subcommands <= commands, f"the pages show no example of {sorted(subcommands - commands)}"


# The several-hosts example runs in tests/test_distributed.py (one process and two).


def test_readme_commands_run(tmp_path):
    """Every command block, in site order, as one bash script in one empty folder."""
    block = "\n".join(_command_blocks())
    for pattern, small in SMALL:
        block = re.sub(pattern, small, block)
    lines, optimised = [], False
    for line in block.replace("\\\n", " ").splitlines():
        words = line.split()
        command = line.split("  #")[0]
        if line.startswith("ride-jax optimise") and not optimised:
            optimised = True
            if "--starts" not in words:
                line = line.replace("ride-jax optimise", "ride-jax optimise --starts 1", 1)
        elif line.startswith("ride-jax ") and (words[1] in RUN_ELSEWHERE or words[1] == "optimise"):
            line = _PARSE + shlex.quote(command)
        lines.append(line)
    script = "set -euo pipefail\n" + "\n".join(lines)
    run = subprocess.run(
        ["bash", "-c", script], cwd=tmp_path, env=_env(), capture_output=True, text=True
    )
    assert run.returncode == 0, (
        f"{script}\n--- stdout\n{run.stdout[-3000:]}\n--- stderr\n{run.stderr[-3000:]}"
    )
