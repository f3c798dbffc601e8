"""README.md against the commands it shows, so that the guide and the commands cannot drift apart.

Every command line in a code block of README.md (a line starting with ``viewseg-`` or ``make``, ``\\``
continuations joined, shell comments dropped) is checked:

- ``viewseg-*``: parsed by that console script's own argparse parser (script -> module from pyproject.toml
  ``[project.scripts]``; the module's ``build_<name>_parser`` / ``build_parser``, else its entry point run with
  ``parse_args`` stopped right after parsing). The training commands also run as far as the config they would train
  with (``--set`` keys and values, presets, label set against class count), with the trainer itself stopped;
- ``make``: the target is a rule of the Makefile and every ``VAR=value`` a variable the Makefile uses.

A failure names the README line and the command's own error. The ``viewseg-*`` lines of docs/*.md are checked the
same way. Also checked: the README is at most 450 lines, and the relative links of README.md and docs/*.md point at
files that exist.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import inspect
import io
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from unittest import mock

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))
MAX_README_LINES = 450


def console_scripts(pyproject: str) -> dict[str, str]:
    """``[project.scripts]`` of pyproject.toml: script name -> "module:function" (tomllib is Python 3.11+)."""
    section = re.search(r"^\[project\.scripts\]\n(.*?)(?=^\[|\Z)", pyproject, re.M | re.S)
    assert section, "pyproject.toml: no [project.scripts]"
    return dict(re.findall(r'^\s*([A-Za-z0-9_.-]+)\s*=\s*"([^"]+)"', section.group(1), re.M))


#: Console script name -> "module:function".
SCRIPTS: dict[str, str] = console_scripts((REPO / "pyproject.toml").read_text())

#: The commands that train: their lines are also resolved to a config (``trainer.train`` stopped).
TRAIN_SCRIPTS = ("viewseg-train", "viewseg-train-2d")


@dataclass(frozen=True)
class CommandLine:
    lineno: int  # line of the page where the command starts
    text: str  # continuations joined
    page: str = "README.md"

    @property
    def argv(self) -> list[str]:
        return shlex.split(self.text, comments=True)

    def where(self) -> str:
        return f"{self.page} line {self.lineno}: {self.text}"


def command_lines(text: str, page: str = "README.md") -> list[CommandLine]:
    """The ``viewseg-*`` and ``make`` lines of the fenced code blocks of ``text`` (the page ``page``)."""
    out: list[CommandLine] = []
    in_block, start, parts = False, 0, []
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            in_block, parts = not in_block, []
            continue
        if not in_block:
            continue
        if not parts:
            start = n
        stripped = line.strip()
        if stripped.endswith("\\"):
            parts.append(stripped[:-1].strip())
            continue
        parts.append(stripped)
        joined = " ".join(p for p in parts if p)
        parts = []
        first = joined.split(maxsplit=1)[0] if joined else ""
        if first.startswith("viewseg-") or first == "make":
            out.append(CommandLine(start, joined, page))
    return out


README_LINES = command_lines(README.read_text())
VIEWSEG_LINES = [c for c in README_LINES if c.argv[0].startswith("viewseg-")]
MAKE_LINES = [c for c in README_LINES if c.argv[0] == "make"]
DOCS_LINES = [c for page in DOCS for c in command_lines(page.read_text(), f"docs/{page.name}")
              if c.argv[0].startswith("viewseg-")]


def _ids(lines: list[CommandLine]) -> list[str]:
    return [f"{Path(c.page).stem}-line{c.lineno}-{c.argv[0]}" for c in lines]


# ---------------------------------------------------------------------------------------------- parsing


def entry_point(script: str):
    module_name, _, func_name = SCRIPTS[script].partition(":")
    module = importlib.import_module(module_name)
    return module, getattr(module, func_name)


def script_parser(script: str) -> argparse.ArgumentParser | None:
    """The argparse parser that ``script`` parses its command line with, from the module's parser function (the
    one whose ``prog`` is the script's name); None when the module has none."""
    module, func = entry_point(script)
    names = [f"build_{func.__name__.removesuffix('_main')}_parser"] if func.__name__.endswith("_main") else []
    for name in [*names, "build_parser"]:
        build = getattr(module, name, None)
        if build is None:
            continue
        parser = build(prog=script) if "prog" in inspect.signature(build).parameters else build()
        if parser.prog == script:
            return parser
    return None


class _Stop(Exception):
    """Raised where a command would start its work, once what is to be checked has run."""


def _last_line(text: str, status) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit status {status}"


def parse_problem(script: str, argv: list[str]) -> str | None:
    """The command's argparse error for ``argv`` (its last line on stderr), or None when it parses."""
    parser = script_parser(script)
    err = io.StringIO()
    original = argparse.ArgumentParser.parse_args
    parsed = []

    def parse_then_stop(self, args=None, namespace=None):
        namespace = original(self, args, namespace)
        parsed.append(namespace)
        raise _Stop

    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            if parser is not None:
                parser.parse_args(argv)
                return None
            with mock.patch.object(argparse.ArgumentParser, "parse_args", parse_then_stop):
                entry_point(script)[1](argv)
        except _Stop:
            return None
        except SystemExit as e:
            if e.code in (0, None):
                return None
            return _last_line(err.getvalue(), e.code)
    return None if parsed else f"{SCRIPTS[script]} returned without parsing its command line"


def test_readme_has_command_lines():
    """The recipes, the demo and the command list are all there to be checked."""
    assert {"viewseg-render", "viewseg-train", "viewseg-eval", "viewseg-robustness",
            "viewseg-convert-official"} <= {c.argv[0] for c in VIEWSEG_LINES}
    assert {"make demo", "make test"} <= {" ".join(c.argv[:2]) for c in MAKE_LINES}


def test_readme_lists_every_console_script():
    missing = sorted(set(SCRIPTS) - {c.argv[0] for c in VIEWSEG_LINES})
    assert not missing, f"README.md: no command line of {', '.join(missing)} in its code blocks"


@pytest.mark.parametrize("line", VIEWSEG_LINES + DOCS_LINES, ids=_ids(VIEWSEG_LINES + DOCS_LINES))
def test_viewseg_line_parses(line: CommandLine):
    script, *argv = line.argv
    assert script in SCRIPTS, f"{line.where()}\n  {script}: not a console script of pyproject.toml"
    problem = parse_problem(script, argv)
    assert problem is None, f"{line.where()}\n  {problem}"


TRAIN_LINES = [c for c in VIEWSEG_LINES + DOCS_LINES if c.argv[0] in TRAIN_SCRIPTS]


@pytest.mark.parametrize("line", TRAIN_LINES, ids=_ids(TRAIN_LINES))
def test_train_line_resolves_to_a_valid_config(line: CommandLine):
    """Presets, ``--set`` keys and values and the config checks, as far as the trainer would start."""
    import viewseg.model
    import viewseg.train.trainer

    script, *argv = line.argv
    err = io.StringIO()
    with mock.patch.object(viewseg.train.trainer, "train", side_effect=_Stop), \
            mock.patch.object(viewseg.model, "tune_cpu_allocator"), \
            contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = entry_point(script)[1](argv)
        except _Stop:
            return
        except SystemExit as e:
            status = e.code
    pytest.fail(f"{line.where()}\n  stopped before training (status {status}): {_last_line(err.getvalue(), status)}")


# ---------------------------------------------------------------------------------------------- make


def makefile_targets(text: str) -> set[str]:
    targets = set()
    for line in text.splitlines():
        if m := re.match(r"([A-Za-z0-9_][A-Za-z0-9_.\- ]*):(?![=:])", line):
            targets.update(m.group(1).split())
    return targets


def makefile_variables(text: str) -> set[str]:
    return set(re.findall(r"^\s*(?:export\s+)?([A-Za-z_][A-Za-z0-9_]*)\s*[?:+]?=", text, re.M)) | \
        set(re.findall(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)", text))


@pytest.mark.parametrize("line", MAKE_LINES, ids=_ids(MAKE_LINES))
def test_make_line_names_a_target(line: CommandLine):
    text = (REPO / "Makefile").read_text()
    targets, variables = makefile_targets(text), makefile_variables(text)
    for arg in line.argv[1:]:
        name, is_variable, _ = arg.partition("=")
        if is_variable:
            assert name in variables, f"{line.where()}\n  Makefile: no variable {name}"
        else:
            assert arg in targets, f"{line.where()}\n  Makefile: no target {arg!r} (targets: {sorted(targets)})"


def test_makefile_parsing_finds_the_known_targets():
    targets = makefile_targets((REPO / "Makefile").read_text())
    assert {"demo", "test", "install"} <= targets
    assert not {t for t in targets if t.startswith(".")} - {".PHONY"}


# ---------------------------------------------------------------------------------------------- the pages


def test_readme_is_at_most_450_lines():
    n = len(README.read_text().splitlines())
    assert n <= MAX_README_LINES, f"README.md: {n} lines, more than {MAX_README_LINES}: move the rest to docs/"


def _relative_links(path: Path) -> list[tuple[int, str]]:
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        for target in re.findall(r"\]\(([^)\s]+)\)", line):
            if not re.match(r"[a-z]+:|#", target):
                out.append((n, target.split("#", 1)[0]))
    return out


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: p.name)
def test_relative_links_resolve(page: Path):
    broken = [f"{page.relative_to(REPO)} line {n}: {t}" for n, t in _relative_links(page)
              if not (page.parent / t).exists()]
    assert not broken, "links to missing files:\n  " + "\n  ".join(broken)
