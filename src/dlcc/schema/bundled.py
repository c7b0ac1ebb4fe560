"""The files bundled in dlcc's data packages (dlcc.scenarios, dlcc.studies): names from an
index of each package's folder, built once per process, so resolving a name reads no file;
descriptions parsed only when listed."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from dlcc.errors import InputError
from dlcc.schema.files import path_exists, read_toml


@cache
def bundled_index(package: str) -> dict[str, Path]:
    """The .toml files bundled in a data package ("dlcc.scenarios") by name: their paths,
    from one listing of the package's folder (no file is read)."""
    folder = resources.files(package)
    return {entry.name[:-5]: Path(str(entry)) for entry in
            sorted(folder.iterdir(), key=lambda p: p.name) if entry.name.endswith(".toml")}


def bundled_descriptions(package: str) -> dict[str, str]:
    """The .toml files bundled in a data package by name, with their one-line descriptions."""
    return {name: str(read_toml(path).get("description", ""))
            for name, path in bundled_index(package).items()}


def resolve_bundled(package: str, kind: str, name_or_path: str | Path) -> Path:
    """The path of a bundled `kind` ("scenario", "study") by name, or of a file given by path
    (which read_toml then checks)."""
    candidate = Path(name_or_path)
    if str(name_or_path) and (candidate.suffix == ".toml" or path_exists(candidate)):
        return candidate
    index = bundled_index(package)
    if str(name_or_path) not in index:
        raise InputError(kind, "name", str(name_or_path), f"not a bundled {kind} "
                         f"({', '.join(index)}) nor an existing .toml file")
    return index[str(name_or_path)]
