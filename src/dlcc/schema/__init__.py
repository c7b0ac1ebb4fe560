"""Validation helpers for every file dlcc reads (robots, scenarios, URDFs, CSVs, run folders).

Every check raises :class:`dlcc.errors.InputError` naming the file, the field, the value and
the rule, so a typo or a wrong number never passes silently. One module per job:

- `files`: regular files below a size cap, strict UTF-8, bounded TOML, plain ASCII decimals;
- `values`: a TOML table's keys and typed values (TOML numbers only: no strings, no
  booleans), arrays of a shape, search intervals and tolerances;
- `paths`: dotted parameter paths and setting them in a raw table (overrides);
- `bundled`: names of the files bundled in dlcc's data packages, from an index;
- `joint_log`: joint-angle CSV logs (measured data, joint tables).

Everything is importable from `dlcc.schema` itself, as before the split.
"""

from dlcc.schema.bundled import bundled_descriptions, bundled_index, resolve_bundled
from dlcc.schema.files import (
    DECIMAL,
    MAX_CSV_BYTES,
    MAX_JSON_BYTES,
    MAX_TOML_BYTES,
    MAX_TOML_DEPTH,
    MAX_URDF_BYTES,
    check_toml_tree,
    parse_decimal,
    parse_toml,
    path_exists,
    read_bytes,
    read_text,
    read_toml,
    toml_value,
)
from dlcc.schema.joint_log import (
    TIME_COLUMN,
    JointLog,
    joint_columns,
    load_joint_log,
    rate_columns,
)
from dlcc.schema.paths import apply_overrides, split_path
from dlcc.schema.values import (
    MAX_BISECTION_STEPS,
    Table,
    bisection_steps,
    check_array,
    check_interval,
    check_number,
    check_tolerance,
    is_number,
)

__all__ = [
    "DECIMAL", "MAX_BISECTION_STEPS", "MAX_CSV_BYTES", "MAX_JSON_BYTES", "MAX_TOML_BYTES",
    "MAX_TOML_DEPTH", "MAX_URDF_BYTES", "TIME_COLUMN", "JointLog", "Table", "apply_overrides",
    "bisection_steps", "bundled_descriptions", "bundled_index", "check_array",
    "check_interval", "check_number", "check_toml_tree",
    "check_tolerance", "is_number", "joint_columns", "load_joint_log", "parse_decimal",
    "parse_toml", "path_exists", "rate_columns", "read_bytes", "read_text", "read_toml",
    "resolve_bundled", "split_path", "toml_value",
]
