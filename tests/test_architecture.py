"""The layering of ARCHITECTURE.md: a stage imports only the foundation and the stages before it.

Every ``import viewseg.X`` / ``from viewseg.X import`` in every module of a stage counts, also the ones inside
functions (a lazy import is still a dependency). The order is the data flow.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Stages in import order: each may import itself and any stage to its left, never one to its right.
LAYERS = ("core", "labelmaps", "scenes", "trajectories", "data", "render", "model", "train", "eval")


def viewseg_imports(source: str, stage: str) -> set[str]:
    """The viewseg stages a module of ``stage`` imports (``viewseg.<stage>``), relative imports resolved to its own."""
    tree = ast.parse(source)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: the file's own stage
                names = [f"viewseg.{stage}"]
            else:
                names = [node.module or ""]
                if node.module == "viewseg":
                    names = [f"viewseg.{a.name}" for a in node.names]
        else:
            continue
        out.update(n.split(".")[1] for n in names if n.startswith("viewseg.") and len(n.split(".")) > 1)
    return out


def violations(layers=LAYERS) -> list[str]:
    bad = []
    for rank, stage in enumerate(layers):
        for path in sorted((REPO / stage).rglob("*.py")):
            for imported in viewseg_imports(path.read_text(), stage):
                if imported not in layers:
                    bad.append(f"{path.relative_to(REPO)} imports viewseg.{imported}, which is not a stage")
                elif layers.index(imported) > rank:
                    bad.append(f"{path.relative_to(REPO)} ({stage}) imports the later stage viewseg.{imported}")
    return bad


def test_every_stage_is_a_layer():
    folders = {p.parent.name for p in REPO.glob("*/__init__.py")} - {"tests", "benchmarks"}
    assert folders == set(LAYERS)


def test_no_stage_imports_a_later_stage():
    assert violations() == []


def test_the_check_fails_when_a_stage_imports_a_later_one():
    # the same tree judged with model placed before train's dependency data: model imports data, so it must fail
    swapped = ("core", "labelmaps", "scenes", "trajectories", "render", "model", "data", "train", "eval")
    assert any("imports the later stage viewseg.data" in v for v in violations(swapped))


@pytest.mark.parametrize("text, expected", [
    ("from viewseg.eval.metrics import X", {"eval"}),
    ("def f():\n    import viewseg.train.trainer", {"train"}),
    ("from viewseg import model as m", {"model"}),
    ("from .batches import X", {"core"}),
])
def test_import_parser(text, expected):
    assert viewseg_imports(text, "core") == expected
