"""mkdocs hooks: the generated parts of the docs site, made at build time from the code itself
so they cannot drift from it.

A page marks where a generated part goes with an HTML comment on a line of its own:

- `<!-- dlcc:cli -->`: every command of the CLI, its usage and its options, walked from
  `dlcc.cli.build_parser()` (only called, never changed);
- `<!-- dlcc:files -->`: every key of the scenario, robot, motors and study files, with its
  type, default, allowed values and bounds, as dlcc's own readers ask for them: the readers
  validate through `dlcc.schema.Table`, so the bundled files (and a few variants) are loaded
  with `Table`'s methods traced, and what each reader asked for is the reference;
- `<!-- dlcc:api -->`: a mkdocstrings `:::` block for each public name of `dlcc`
  (`dlcc.__all__`, each documented where `dlcc._LAZY` says it is defined);
- `<!-- dlcc:layers -->`: the layer diagram, from the stage map of tests/test_layers.py and
  the package's modules.

Each generator is a plain function (`cli_reference()`, `file_reference()`, `api_reference()`,
`layer_diagram()`) that tests can call too.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"^<!-- dlcc:([a-z]+) -->$", re.M)


# -- the command line ------------------------------------------------------------------------

def _cell(text: object) -> str:
    """Text fit for one cell of a markdown table."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _option_row(action: argparse.Action) -> str:
    if action.option_strings:
        name = ", ".join(f"`{o}`" for o in action.option_strings)
        if action.nargs != 0:
            metavar = action.metavar or action.dest.upper()
            name += f" `{metavar}`"
    else:
        name = f"`{action.metavar or action.dest}`"
    facts = []
    if action.choices is not None and not isinstance(action, argparse._SubParsersAction):
        facts.append("one of " + ", ".join(f"`{c}`" for c in action.choices))
    if action.type is not None:
        facts.append(getattr(action.type, "__name__", str(action.type)))
    if isinstance(action, argparse._AppendAction):
        facts.append("repeatable")
    if action.required and action.option_strings:
        facts.append("required")
    if action.default not in (None, argparse.SUPPRESS, False, []) and action.nargs != 0:
        facts.append(f"default `{action.default}`")
    help_text = (action.help or "") % {"default": action.default, "prog": ""} \
        if action.help and "%(" in action.help else (action.help or "")
    return f"| {name} | {_cell(help_text)} | {_cell('; '.join(facts))} |"


def _options_table(parser: argparse.ArgumentParser) -> list[str]:
    actions = [a for a in parser._actions if not isinstance(a, argparse._HelpAction)
               and not isinstance(a, argparse._SubParsersAction)]
    if not actions:
        return ["No arguments."]
    return ["| argument | what it does | type, default |", "|---|---|---|",
            *(_option_row(a) for a in actions)]


def cli_reference() -> str:
    """Markdown for every command of `dlcc`, from the argparse parser the CLI runs."""
    from dlcc.cli import build_parser

    parser = build_parser()
    lines = ["```text", parser.format_usage().strip(), "```", "", *_options_table(parser), ""]
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {choice.dest: choice.help for choice in subparsers._choices_actions}
    for name, command in subparsers.choices.items():
        usage = " ".join(command.format_usage().split())
        lines += [f"### dlcc {name}", "", _cell(helps.get(name) or command.description or ""),
                  "", "```text", usage.removeprefix("usage: "), "```", "",
                  *_options_table(command), ""]
    return "\n".join(lines)


# -- the file reference: dlcc's readers, traced ------------------------------------------------

KINDS = {  # the function that makes a root Table -> the kind of file it reads
    "scenario_fields": "scenario", "urdf_record": "scenario", "parse_description": "robot",
    "_motor_file": "motors", "parse_study": "study", "parse_urdf_record": "urdf",
    "_urdf_robot_file": "urdf-file",
}
TYPED = ("string", "boolean", "number", "integer", "array", "sub", "subs")


@dataclass
class Key:
    """What the readers asked of one key of one table, over every load traced."""

    kinds: set[str] = field(default_factory=set)
    defaults: list = field(default_factory=list)  # one per read with a default
    required: bool = False  # read once with no default
    checked: bool = False  # asked with has() first: read only when given
    choices: tuple | None = None
    bounds: dict[str, set] = field(default_factory=dict)
    shapes: set[tuple] = field(default_factory=set)

    def type_text(self) -> str:
        if "sub" in self.kinds:
            return "table"
        if "subs" in self.kinds:
            return "array of tables `[[...]]`"
        if "array" in self.kinds:
            dims = [{len(set(d)) == 1 and d[0] != -1: str(d[0])}.get(True, "n")
                    for d in zip(*self.shapes, strict=True)]
            if len({len(s) for s in self.shapes}) != 1:
                return "array of numbers"
            if "value" in self.kinds and len(dims) == 1:  # read as a number or an array
                return "one number per joint, or one number for all"
            return f"array of {' x '.join(dims)} numbers"
        for kind in ("string", "boolean", "number", "integer"):
            if kind in self.kinds:
                return {"integer": "whole number"}.get(kind, kind)
        return "TOML value (checked by its reader)"

    def default_text(self) -> str:
        if self.defaults:
            shown = {repr(d.tolist() if hasattr(d, "tolist") else d) for d in self.defaults}
            if len(shown) > 1 or any("/" in text or ".urdf" in text for text in shown):
                return "depends on the file"
            text = shown.pop()
            return "absent" if text == "None" else f"`{text}`"
        if self.checked:
            return "optional"
        return "**required**" if self.required else "optional"

    def rule_text(self) -> str:
        rules = []
        if self.choices:
            rules.append("one of " + ", ".join(f"`{c}`" for c in self.choices))
        names = {"minimum": ">=", "exclusive_minimum": ">", "maximum": "<="}
        for bound, values in self.bounds.items():
            if len(values) > 1:
                rules.append(f"{names[bound]} a limit that depends on the file")
            else:
                value = next(iter(values))
                rules.append(f"{names[bound]} {value:g}" if isinstance(value, float)
                             else f"{names[bound]} {value}")
        return ", ".join(rules)


def _normal(prefix: str) -> str:
    return re.sub(r"\[\d+\]", "[i]", prefix)


@contextmanager
def _traced(found: dict[str, dict[str, dict[str, Key]]]):
    """Record every key dlcc's readers ask a Table for, by file kind and table."""
    import sys

    from dlcc.schema.values import Table

    kinds: dict[str, str] = {}
    original = {name: getattr(Table, name) for name in ("__init__", "raw", "has", *TYPED)}

    def init(self, data, source, prefix=""):
        original["__init__"](self, data, source, prefix)
        if not prefix:
            caller = sys._getframe(1).f_code.co_name
            if caller in KINDS:
                kinds[str(source)] = KINDS[caller]
                if caller == "urdf_record":  # a scenario's [robot] table of choices
                    self.prefix = "robot"  # shown as its path in the scenario

    def key_of(self, key) -> Key | None:
        kind = kinds.get(self.source)
        if kind is None:
            return None
        table = found.setdefault(kind, {}).setdefault(_normal(self.prefix), {})
        return table.setdefault(key, Key())

    depth = [0]  # inside a typed read: its own raw() is not a read of its own

    def wrap(name: str) -> Callable:
        def method(self, key, *args, **kwargs):
            entry = key_of(self, key) if depth[0] == 0 else None
            if entry is not None:
                _record(entry, name, args, kwargs)
            depth[0] += 1
            try:
                return original[name](self, key, *args, **kwargs)
            finally:
                depth[0] -= 1
        return method

    Table.__init__ = init
    for name in ("raw", "has", *TYPED):
        setattr(Table, name, wrap(name))
    try:
        yield
    finally:
        for name, method in original.items():
            setattr(Table, name, method)


def _record(entry: Key, name: str, args: tuple, kwargs: dict) -> None:
    """One read of a key: its kind, default, choices, bounds and shape."""
    if name == "has":
        if not entry.kinds:
            entry.checked = True
        return
    entry.kinds.add("value" if name == "raw" else name)
    if name == "array":
        entry.shapes.add(tuple(args[0]))
        args = args[1:]
    if name == "sub":
        required = args[0] if args else kwargs.get("required", True)
        args = () if required else (None,)
    default = args[0] if args else kwargs.get("default", ...)
    if default is ...:
        entry.required = True
    else:
        entry.defaults.append(default)
    if name == "string":
        choices = args[1] if len(args) > 1 else kwargs.get("choices")
        entry.choices = tuple(choices) if choices else entry.choices
    for bound in ("minimum", "exclusive_minimum", "maximum"):
        if kwargs.get(bound) is not None:
            entry.bounds.setdefault(bound, set()).add(kwargs[bound])


LAW_TABLES = {"pid-fl": {"integral_pole": [3.0, 3.0]},  # twolink-ptp: per joint, 2 values
              "sliding-mode": {"lambda": [4.0, 4.0], "switching_gain": [1.0, 1.0],
                               "boundary_layer": [0.1, 0.1]},
              "adaptive": {"lambda": [4.0, 4.0], "damping": [1.0, 1.0], "adaptation_gain": 20.0},
              "lqr": {"q": [100.0, 100.0, 1.0, 1.0], "r": 0.01},
              "sdre": {"q": [100.0, 100.0, 1.0, 1.0], "r": [0.01, 0.01]}}
VARIANTS = ({"controller.law": "pid-fl", "controller.pid-fl": {"ki": [1.0, 1.0]}},
            {"controller.natural_frequency": None, "controller.damping_ratio": None,
             "controller.kp": [100.0, 100.0], "controller.kd": [20.0, 20.0]},
            {"controller.natural_frequency": [15.0, 15.0], "controller.damping_ratio": [1.0, 1.0]},
            {"initial_joint_offset": [0.01, 0.0], "until_s": 0.5})


def _loads() -> list[Callable[[], object]]:
    """The loads traced: every bundled scenario and study, the URDF example, and variants that
    reach the readers no bundled file does (each control law's table, the ki spelling)."""
    import dlcc
    from dlcc.analysis.study_spec import bundled_studies
    from dlcc.simulation.scenario import bundled_scenarios

    calls: list[Callable[[], object]] = []
    for name in bundled_scenarios():
        calls.append(lambda name=name: dlcc.load_scenario(name))
    example = str(ROOT / "examples" / "ur5like" / "ur5like-ptp.toml")
    calls.append(lambda: dlcc.load_scenario(example))
    for law, table in LAW_TABLES.items():
        calls.append(lambda law=law, table=table: dlcc.load_scenario(
            "twolink-ptp", {"controller.law": law, f"controller.{law}": table}))
    for overrides in VARIANTS:
        calls.append(lambda overrides=overrides: dlcc.load_scenario("twolink-ptp", overrides))
    for name in bundled_studies():
        calls.append(lambda name=name: dlcc.load_study(name))
    calls.append(_urdf_robot_file_load)
    return calls


URDF_ROBOT_FILE = """urdf = "example-robot-data:{arm}"
tip = "tool0"
[[links]]
armature = 0.1
"""


def _urdf_robot_file_load() -> object:
    """Load two URDF robot files (none is bundled; two, so the defaults that depend on the
    file say so): the reader of their own keys, traced."""
    import tempfile

    import dlcc

    with tempfile.TemporaryDirectory() as folder:
        for arm in ("ur5", "ur10"):
            path = Path(folder) / f"my-{arm}.toml"
            path.write_text(URDF_ROBOT_FILE.format(arm=arm))
            dlcc.load_robot(path)


@cache
def traced_keys() -> dict[str, dict[str, dict[str, Key]]]:
    """Every key the readers asked for, by file kind ("scenario", ...) and table path."""
    from dlcc.model import description
    from dlcc.simulation import scenario

    found: dict[str, dict[str, dict[str, Key]]] = {}
    # the files parsed anew, not found remembered from earlier loads in this process
    description._PARSED.clear()
    scenario._LOADED.clear()
    with _traced(found), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # puma560's published inertias: a warning on load
        for load in _loads():
            load()
    return found


FILE_TITLES = {
    "scenario": "Scenario files (`src/dlcc/scenarios/*.toml`)",
    "robot": "Robot files (TOML, standard DH: `src/dlcc/robots/*.toml`)",
    "motors": "Motors files (`<stem>.motors.toml` beside a URDF)",
    "study": "Study files (`src/dlcc/studies/*.toml`)",
    "urdf": "A URDF arm's record (the paths `--set robot.*`, studies and `threshold` take)",
    "urdf-file": "URDF robot files (TOML with a top-level `urdf`; their other keys as a "
                 "scenario's `[robot]` table and the record above give them)",
}


def file_reference() -> str:
    """Markdown tables of every key of every file kind, from dlcc's traced readers."""
    found = traced_keys()
    lines = []
    for kind, title in FILE_TITLES.items():
        lines += [f"### {title}", ""]
        for table in sorted(found.get(kind, {}), key=lambda t: (t != "", t)):
            keys = found[kind][table]
            lines += [f"**{'[' + table + ']' if table else 'top level'}**", "",
                      "| key | type | default | allowed |", "|---|---|---|---|"]
            lines += [f"| `{key}` | {_cell(entry.type_text())} | {_cell(entry.default_text())} "
                      f"| {_cell(entry.rule_text())} |" for key, entry in sorted(keys.items())]
            lines.append("")
    return "\n".join(lines)


# -- the Python API --------------------------------------------------------------------------

API_GROUPS = (
    ("Computations", lambda n, m: n[0].islower()),
    ("Results", lambda n, m: n[0].isupper() and not n.endswith(("Status", "Error"))
     and n not in ("Robot", "Scenario")),
    ("Robots and scenarios", lambda n, m: n in ("Robot", "Scenario")),
    ("Outcomes", lambda n, m: n.endswith("Status")),
    ("Errors", lambda n, m: n.endswith("Error")),
)


def api_reference() -> str:
    """mkdocstrings blocks for every public name of dlcc, where it is defined."""
    import dlcc

    where = {**dlcc._LAZY, "InputError": "dlcc.errors", "UnreachableError": "dlcc.errors"}
    missing = sorted(set(dlcc.__all__) - set(where))
    if missing:
        raise RuntimeError(f"dlcc.__all__ names without a home: {missing}")
    lines = []
    for title, belongs in API_GROUPS:
        names = [n for n in dlcc.__all__ if belongs(n, where[n])]
        lines += [f"## {title}", ""]
        for name in names:
            lines += [f"::: {where[name]}.{name}", "    options:",
                      "      heading_level: 3", f'      heading: "dlcc.{name}"',
                      f'      toc_label: "dlcc.{name}"', ""]
    return "\n".join(lines)


# -- the layers ------------------------------------------------------------------------------

def _layer_map():
    spec = importlib.util.spec_from_file_location("dlcc_test_layers",
                                                  ROOT / "tests" / "test_layers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def layer_diagram() -> str:
    """The stages of tests/test_layers.py, lowest first, each with its modules."""
    layers = _layer_map()
    by_stage: dict[str, list[str]] = {stage: [] for stage in layers.STAGES}
    for module in sorted(layers.package_modules()):
        stage = layers.stage_of(module)
        if stage in by_stage:
            by_stage[stage].append(module)
    lines = ["| stage (imports only itself and the rows above) | modules |", "|---|---|"]
    for number, (stage, modules) in enumerate(by_stage.items(), 1):
        shown = ", ".join(f"`{m}`" for m in modules)
        lines.append(f"| {number}. {stage} | {shown} |")
    return "\n".join(lines)


GENERATORS = {"cli": cli_reference, "files": file_reference, "api": api_reference,
              "layers": layer_diagram}


def on_page_markdown(markdown: str, page, config, files) -> str:
    """Replace each `<!-- dlcc:NAME -->` line by what its generator makes."""
    return MARKER.sub(lambda match: GENERATORS[match.group(1)](), markdown)
