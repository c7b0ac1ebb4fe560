"""The README's headline numbers are what the code computes: each table row and each quoted
study figure is read from README.md and recomputed here (the README is the claim, dlcc the
check; nothing here is a stored output of dlcc)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
KG = 5e-4  # kg: the README prints DLCCs to 1 g


def _binding_names(result) -> tuple[str, ...]:
    """The constraints that set a DLCC, as names (a tuple or a legacy "a and b" string)."""
    limited = result.limited_by
    if limited is None:
        return ()
    return tuple(limited) if not isinstance(limited, str) else tuple(limited.split(" and "))


def _table(header: str) -> list[list[str]]:
    """The rows (cells stripped) of the README table whose header line starts with `header`."""
    start = README.index(header)
    rows = []
    for line in README[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        rows.append([cell.strip() for cell in line.strip("|").split("|")])
    return rows


RESULTS = _table("| scenario | DLCC (1 g resolution) |")


def test_the_results_table_names_every_bundled_paper_and_puma_scenario():
    names = [re.match(r"`([a-z0-9-]+)`", row[0]).group(1) for row in RESULTS]
    assert names == ["paper-ptp", "paper-circle-torque", "paper-circle-accuracy",
                     "paper-circle-torque-ramp", "paper-circle-accuracy-ramp", "puma560-ptp"]


@pytest.mark.parametrize("row", RESULTS, ids=[row[0].split("`")[1] for row in RESULTS])
def test_results_table_row_is_what_the_search_finds(row):
    """DLCC, binding constraint (and its joint and time where the row gives them) and both
    capacities (">= x" meaning above the ceiling x) of one row of "Results on the bundled
    scenarios"."""
    import dlcc

    name = row[0].split("`")[1]
    dlcc_kg = float(re.fullmatch(r"\*\*([0-9.]+) kg\*\*", row[1]).group(1))
    binds = re.match(r"(error|torque)", row[2]).group(1)
    found = dlcc.capacity(name)
    assert found.dlcc_kg == pytest.approx(dlcc_kg, abs=KG)
    assert binds in _binding_names(found)
    where = re.search(r"joint (\d) at t = ([0-9.]+) s", row[2])
    if where:
        part = found.capacity_under(binds)
        assert part.joint == int(where.group(1))
        assert part.time_s == pytest.approx(float(where.group(2)), abs=5e-4)
    for cell, constraint in zip(row[3].split("/"), ("error", "torque"), strict=True):
        number = re.search(r"(>= )?([0-9.]+) kg", cell)
        part = found.capacity_under(constraint)
        if number.group(1):  # above the ceiling
            assert part.capacity_kg >= float(number.group(2)) - KG
            assert found.ceiling_kg == pytest.approx(float(number.group(2)))
        else:
            assert part.capacity_kg == pytest.approx(float(number.group(2)), abs=KG)
