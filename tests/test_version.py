"""The version is written once, in pyproject.toml; dlcc and its records read it back."""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

import dlcc
from dlcc.provenance import versions

ROOT = Path(__file__).resolve().parents[1]


def test_the_version_comes_from_pyproject_through_the_metadata():
    written = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert dlcc.__version__ == metadata.version("dlcc") == written
    assert versions()["dlcc_version"] == written
    assert "__version__ =" not in (ROOT / "src" / "dlcc" / "__init__.py").read_text()


def test_a_simulation_reads_the_version_without_importlib_metadata():
    """With the kernel loaded its baked-in version (pyproject.toml's, through the build) is
    dlcc.__version__: a fresh process's simulation and its provenance never import
    importlib.metadata (15 ms), and the version it records is pyproject's."""
    import subprocess
    import sys

    written = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    code = ("import sys, dlcc\n"
            "result = dlcc.simulate('twolink-ptp')\n"
            "print(result.provenance.dlcc_version, 'importlib.metadata' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == [written, "False"]
