"""What `import dlcc` and a plain simulation pull in: heavy dependencies only when used."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("pinocchio", "scipy", "mujoco", "distributed", "dask", "matplotlib")


def imported_after(code: str) -> list[str]:
    """The heavy top-level packages loaded after running `code` in a fresh interpreter."""
    probe = (f"import sys\n{code}\n"
             f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout.strip()
    return [name for name in out.split(",") if name]


def test_import_dlcc_loads_no_heavy_dependency():
    assert imported_after("import dlcc") == []


def test_fixed_step_simulation_needs_only_pinocchio():
    loaded = imported_after("import dlcc\nresult = dlcc.simulate('paper-ptp')\n"
                            "assert result.status == 'ok'")
    assert loaded == ["pinocchio"]


def test_lazy_names_resolve():
    import dlcc

    assert {"capacity", "simulate", "load_robot", "load_scenario", "Robot"} <= set(dir(dlcc))
    assert dlcc.load_robot("seed6r").dof == 6
    try:
        dlcc.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("unknown attribute resolved")
