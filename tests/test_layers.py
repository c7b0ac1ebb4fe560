"""The package's layering, as the README draws it: a module imports (at module level) only
modules of its own stage or lower ones. Imports inside functions (a result's save/load/plot
reaching the io layer or plots on demand) are the documented exception."""

from __future__ import annotations

import ast
from pathlib import Path

STAGES = (
    ("foundations", {"errors", "outcomes", "records", "schema"}),
    ("model", {"model"}),
    ("dynamics", {"dynamics", "kinematics", "robot"}),
    ("control", {"trajectory", "motors", "controller"}),
    ("simulation", {"sensors", "closedloop", "kernel", "mujoco_plant", "mjcf", "metrics",
                    "constraints", "scenario", "runner"}),
    ("analysis", {"evaluation", "capacity_search", "tradeoff", "executors", "compare",
                  "experiment"}),
    ("io and views", {"output", "rundir", "plots", "cli"}),
)
PACKAGE = Path(__file__).resolve().parents[1] / "src" / "dlcc"
RANK = {module: rank for rank, (_, modules) in enumerate(STAGES) for module in modules}


def module_level_imports(path: Path) -> set[str]:
    """dlcc modules imported by the module's top-level statements (not under TYPE_CHECKING)."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        for inner in ast.walk(node) if isinstance(node, ast.If | ast.Try) else [node]:
            if isinstance(inner, ast.ImportFrom) and (inner.module or "").startswith("dlcc."):
                names.add(inner.module.split(".")[1])
            elif isinstance(inner, ast.Import):
                names |= {a.name.split(".")[1] for a in inner.names
                          if a.name.startswith("dlcc.")}
    return names


def test_every_module_has_a_stage():
    modules = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__"}
    assert modules == set(RANK), modules ^ set(RANK)


def test_no_module_imports_a_higher_stage():
    upward = []
    for module, rank in RANK.items():
        for imported in module_level_imports(PACKAGE / f"{module}.py"):
            if imported in RANK and RANK[imported] > rank:
                upward.append(f"{module} ({STAGES[rank][0]}) imports {imported} "
                              f"({STAGES[RANK[imported]][0]})")
    assert upward == []


def test_the_layer_check_sees_an_upward_import(tmp_path):
    """The check itself: an upward import is found."""
    bad = tmp_path / "bad.py"
    bad.write_text("from dlcc.plots import pareto\n\ndef f():\n    from dlcc.cli import main\n")
    assert module_level_imports(bad) == {"plots"}
