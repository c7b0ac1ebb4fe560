"""The package's layering, as the README draws it: a module imports (at module level) only
modules of its own stage or lower ones. Imports inside functions (a result's save/load/plot
reaching the io layer or plots on demand) are the documented exception."""

from __future__ import annotations

import ast
from pathlib import Path

# The stages, lowest first: the foundations are the package's top-level modules; each other
# stage is a subpackage; the views (plots, cli) are top-level modules above everything.
STAGES = ("foundations", "model", "dynamics", "control", "simulation", "analysis", "io", "views")
FOUNDATIONS = {"errors", "outcomes", "records", "schema"}
VIEWS = {"plots", "cli", "report"}
DATA = {"robots", "scenarios", "studies"}  # packages of data files, found with importlib.resources
PACKAGE = Path(__file__).resolve().parents[1] / "src" / "dlcc"


def stage_of(module: str) -> str:
    """The stage of a dotted module name below dlcc ("simulation.runner" -> "simulation")."""
    head = module.split(".")[0]
    if head in FOUNDATIONS:
        return "foundations"
    if head in VIEWS:
        return "views"
    return head


def package_modules() -> dict[str, Path]:
    """Every module of the package as its dotted name below dlcc."""
    found = {}
    for path in PACKAGE.rglob("*.py"):
        relative = path.relative_to(PACKAGE).with_suffix("")
        if relative.name == "__init__":
            relative = relative.parent
        if str(relative) != "." and relative.parts[0] not in DATA:
            found[".".join(relative.parts)] = path
    return found


def module_level_imports(path: Path) -> set[str]:
    """dlcc modules imported by the module's top-level statements (not under TYPE_CHECKING)."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        for inner in ast.walk(node) if isinstance(node, ast.If | ast.Try) else [node]:
            if isinstance(inner, ast.ImportFrom) and (inner.module or "").startswith("dlcc."):
                names.add(inner.module[len("dlcc."):])
            elif isinstance(inner, ast.Import):
                names |= {a.name[len("dlcc."):] for a in inner.names
                          if a.name.startswith("dlcc.")}
    return names


def test_every_module_belongs_to_a_stage():
    unknown = {m for m in package_modules() if stage_of(m) not in STAGES}
    assert unknown <= {"_kernel"}, unknown
    assert {stage_of(m) for m in package_modules()} == set(STAGES)


def test_no_module_imports_a_higher_stage():
    rank = {stage: i for i, stage in enumerate(STAGES)}
    upward = []
    for module, path in package_modules().items():
        for imported in module_level_imports(path):
            if stage_of(imported) in rank and rank[stage_of(imported)] > rank[stage_of(module)]:
                upward.append(f"{module} ({stage_of(module)}) imports {imported} "
                              f"({stage_of(imported)})")
    assert upward == []


def test_the_layer_check_sees_an_upward_import(tmp_path):
    """The check itself: an upward import is found; one inside a function is not counted."""
    bad = tmp_path / "bad.py"
    bad.write_text("from dlcc.plots import pareto\n\ndef f():\n    from dlcc.cli import main\n")
    assert module_level_imports(bad) == {"plots"}
    assert stage_of("plots") == "views" and stage_of("simulation.runner") == "simulation"
