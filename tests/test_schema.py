"""Typed reading of input files: regular files only, size caps, strict UTF-8, typed numbers."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dlcc.errors import InputError
from dlcc.schema import (
    MAX_TOML_BYTES,
    check_array,
    check_number,
    parse_decimal,
    parse_toml,
    read_bytes,
    read_toml,
    toml_value,
)


def refused(function, *args) -> InputError:
    with pytest.raises(InputError) as caught:
        function(*args)
    return caught.value


def test_directory_is_refused(tmp_path):
    error = refused(read_toml, tmp_path)
    assert error.source == str(tmp_path) and "directory" in error.rule


def test_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "robot.toml"
    os.mkfifo(fifo)
    assert "not a regular file" in refused(read_toml, fifo).rule


def test_device_is_refused_instead_of_read_until_memory_runs_out():
    assert "not a regular file" in refused(read_toml, "/dev/zero").rule


@pytest.mark.parametrize("name", ["a" * 5000, "bad\0name.toml"], ids=["too-long", "nul"])
def test_unusable_file_names_are_refused(name):
    assert "cannot be opened" in refused(read_toml, name).rule


def test_missing_file_is_refused(tmp_path):
    assert refused(read_toml, tmp_path / "none.toml").rule == "file does not exist"


def test_size_cap(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"# " + b"x" * MAX_TOML_BYTES + b"\n")
    assert f"{MAX_TOML_BYTES} bytes" in refused(read_toml, path).rule
    assert read_bytes(path, MAX_TOML_BYTES + 10) == path.read_bytes()


def test_invalid_utf8_names_the_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b'name = "x"\n\n\xff\xfe = 1\n')
    error = refused(read_toml, path)
    assert error.field == "line 3" and "UTF-8" in error.rule and error.source == str(path)


def test_nesting_3000_deep_is_refused(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
    assert "nested too deeply" in refused(read_toml, path).rule


@pytest.mark.parametrize("value", [
    ["0", "0", "-9.81"], [True, False, True], ["\uff11", 0.0, 0.0], ["1e3", 0.0, 0.0],
    [1.0, None, 2.0], [1.0, [2.0], 3.0], "1 2 3",
])
def test_arrays_take_numbers_only(value):
    error = refused(check_array, "f.toml", "gravity", value, (3,))
    assert error.source == "f.toml" and error.field == "gravity" and error.value == value


@pytest.mark.parametrize("value", ["1", True, None, [1.0]])
def test_numbers_take_numbers_only(value):
    assert refused(check_number, "f.toml", "mass", value).rule == "must be a number"


def test_numbers_and_arrays_accept_ints_floats_and_numpy():
    assert check_number("f", "x", 3) == 3.0 and check_number("f", "x", np.float32(0.5)) == 0.5
    np.testing.assert_array_equal(check_array("f", "x", [[1, 2.5], [3, 4]], (2, 2)),
                                  [[1, 2.5], [3, 4]])
    np.testing.assert_array_equal(check_array("f", "x", np.arange(3), (-1,)), [0, 1, 2])


@pytest.mark.parametrize("text", ["1_0", "\xa01", "1\u2009", "\u0661", "\u0661.\u0665",
                                  "nan", "inf", "-infinity", "0x10", "1,5", "", "1e999"])
def test_text_numbers_are_plain_ascii_decimals(text):
    error = refused(parse_decimal, "m.csv", "line 2, column t_s", text)
    assert error.value == text and error.field == "line 2, column t_s"


@pytest.mark.parametrize(("text", "value"), [("1", 1.0), (" -2.5 ", -2.5), (".5", 0.5),
                                             ("5.", 5.0), ("+1E-3", 1e-3), ("7e2", 700.0)])
def test_plain_decimals_are_read(text, value):
    assert parse_decimal("m.csv", "c", text) == value


# -- bundled names from an index (issue 22 item 4) ---------------------------------------------
def test_a_bundled_name_resolves_without_reading_any_file(monkeypatch):
    from importlib import resources

    import dlcc.schema.bundled as bundled

    def no_reading(path):
        raise AssertionError(f"read {path}")

    monkeypatch.setattr(bundled, "read_toml", no_reading)
    path = bundled.resolve_bundled("dlcc.scenarios", "scenario", "paper-ptp")
    assert path.name == "paper-ptp.toml" and path.is_file()
    on_disk = sorted(entry.name[:-5] for entry in resources.files("dlcc.scenarios").iterdir()
                     if entry.name.endswith(".toml"))
    assert sorted(bundled.bundled_index("dlcc.scenarios")) == on_disk
    with pytest.raises(InputError, match="not a bundled scenario"):
        bundled.resolve_bundled("dlcc.scenarios", "scenario", "paper-ptpp")


def test_the_split_modules_are_the_names_schema_exports():
    import dlcc.schema as schema
    from dlcc.schema import bundled, files, joint_log, paths, values

    for name in schema.__all__:
        owner = getattr(schema, name)
        assert any(getattr(module, name, None) is owner
                   for module in (bundled, files, joint_log, paths, values)), name


def test_records_write_infinities_as_standard_json_numbers_and_read_them_back(tmp_path):
    """A record holds only standard JSON (no "inf" string, no Infinity token): +-inf as the
    largest double, read back as +-inf; NaN as null; an old record's "inf" strings still
    load."""
    import json
    import math

    from dlcc.io.output import write_json
    from dlcc.io.rundir import read_result_json
    from dlcc.records import json_float

    path = write_json(tmp_path / "r.json", {"up": math.inf, "down": [-math.inf, 1.5],
                                            "none": math.nan})
    text = path.read_text()
    assert "inf" not in text.lower() and "nan" not in text.lower()
    strict = json.loads(text, parse_constant=lambda token: pytest.fail(token))
    assert strict["up"] == 1.7976931348623157e308 and strict["none"] is None
    back = read_result_json(path)
    assert back["up"] == math.inf and back["down"] == [-math.inf, 1.5]
    assert json_float("inf") == math.inf  # records of older dlcc


def test_a_path_typo_names_the_unknown_key_and_the_allowed_ones():
    """robot.link[3].armature (links misspelt): the error names 'link' and lists the keys
    the record has, not "has no row 3 (it has 0)"."""
    from dlcc.simulation.scenario import load_scenario

    with pytest.raises(InputError) as caught:
        _ = load_scenario("twolink-ptp", {"robot.link[1].armature": 0.1}).robot_assumptions
    text = str(caught.value)
    assert "unknown key 'link'" in text and "links" in text and "motors" in text
    assert "has no row" not in text
    with pytest.raises(InputError) as caught:  # a row past the end still says how many
        _ = load_scenario("twolink-ptp", {"robot.links[5].armature": 0.1}).robot_assumptions
    assert "has no row 5 (it has 2)" in str(caught.value)


TOML_LEAVES = (st.booleans() | st.integers(-2**63, 2**63 - 1) | st.floats(allow_nan=False)
               | st.text())
TOML_VALUES = st.recursive(TOML_LEAVES, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(), inner, max_size=4), max_leaves=12)


@given(TOML_VALUES)
def test_a_value_written_as_toml_reads_back_equal(value):
    """Every value dlcc writes into a TOML file (identified.toml keeps a given file's values
    this way) reads back equal: infinities, quotes, control characters and nesting included
    (json.dumps wrote an infinite joint limit as Infinity, which TOML refuses)."""
    assert parse_toml(f"x = {toml_value(value)}", "test")["x"] == value


def test_nan_written_as_toml_reads_back_as_nan():
    assert math.isnan(parse_toml(f"x = {toml_value(math.nan)}", "test")["x"])
