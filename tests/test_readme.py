"""Every ```python block of README.md runs as written (each in a fresh namespace)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_readme_has_python_blocks():
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i + 1}" for i in range(len(BLOCKS))])
@pytest.mark.slow
def test_readme_block_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    try:
        exec(compile(code, str(README), "exec"), {"__name__": "readme"})
    finally:
        plt.close("all")


@pytest.mark.slow
def test_readme_controllers_table_is_what_the_bundled_study_computes():
    """The paper-ptp column of the README's "DLCC by controller" table: each law's DLCC, what
    binds and both capacities, as the seed6r-controllers study's settings compute them."""
    from dlcc.analysis.controllers import controllers
    from dlcc.analysis.study_spec import load_study

    rows = re.findall(r"^\| `([a-z-]+)` \| \*\*([0-9.]+) kg\*\* \| (\w+) \(joint (\d), "
                      r"[0-9.]+ s\) \| ([0-9.]+) / (>= )?([0-9.]+) kg \|", README.read_text(),
                      flags=re.M)
    assert [row[0] for row in rows] == ["fl", "pd-gravity", "pid-fl", "sliding-mode",
                                        "adaptive"]
    study = load_study("seed6r-controllers")
    compared = controllers(study.base_scenario(), [row[0] for row in rows])
    for (law, dlcc, binds, joint, error, _, torque), found in zip(rows, compared.capacities,
                                                                   strict=True):
        assert found.dlcc_kg == pytest.approx(float(dlcc), abs=5e-4), law
        assert " and ".join(found.limited_by) == binds and found.binding.joint == int(joint), law
        assert found.error.capacity_kg == pytest.approx(float(error), abs=5e-4), law
        assert found.torque.capacity_kg == pytest.approx(float(torque), abs=5e-4), law
