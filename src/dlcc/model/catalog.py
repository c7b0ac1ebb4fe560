"""Robots by catalog name: "example-robot-data:ur5" is a URDF of the example-robot-data
package (PyPI) with dlcc's default choices for it (tip frame, motors), from
src/dlcc/robots/catalog/example-robot-data.toml."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

from dlcc.errors import InputError
from dlcc.schema import Table, read_toml

PACKAGE = "example-robot-data"
PREFIX = PACKAGE + ":"
DATA_FOLDER = ("share", "example-robot-data", "robots")  # in the wheel's cmeel prefix


@dataclass(frozen=True)
class CatalogArm:
    """One arm of the catalog: its URDF (relative to the package's robots folder) and the
    defaults dlcc takes for it."""

    name: str  # "example-robot-data:ur5"
    description: str
    urdf: str
    tip: str
    motors: str


def is_catalog_name(name: str | Path) -> bool:
    """Whether `name` asks for a catalog arm ("example-robot-data:...")."""
    return isinstance(name, str) and name.startswith(PREFIX)


@cache
def catalog() -> dict[str, CatalogArm]:
    """The catalog's arms by full name, in file order."""
    entry = resources.files("dlcc.robots") / "catalog" / f"{PACKAGE}.toml"
    with resources.as_file(entry) as path:
        data = read_toml(path)
        arms = {}
        for key in data:
            table = Table(data, path).sub(key)
            arm = CatalogArm(name=PREFIX + key, description=table.string("description"),
                             urdf=table.string("urdf"), tip=table.string("tip"),
                             motors=table.string("motors", choices=("urdf-limits",)))
            table.finish()
            arms[arm.name] = arm
    return arms


def catalog_arm(name: str) -> CatalogArm:
    """The catalog entry of a name, or InputError listing the names there are."""
    arms = catalog()
    if name not in arms:
        raise InputError("robot", "name", name, f"not an arm dlcc knows in {PACKAGE}; known: "
                         f"{', '.join(arms)}")
    return arms[name]


@cache
def data_folder() -> Path:
    """The installed example-robot-data's robots folder (found through the distribution's
    own file list, so any install prefix works); InputError if the package is missing."""
    from importlib import metadata

    try:
        distribution = metadata.distribution(PACKAGE)
    except metadata.PackageNotFoundError:
        raise InputError("robot", "name", PACKAGE, f"needs the {PACKAGE} package, which is "
                         f"not installed: pip install {PACKAGE} (a dependency of dlcc)") from None
    for file in distribution.files or ():
        parts = file.parts
        for start in range(len(parts) - len(DATA_FOLDER)):
            if parts[start:start + len(DATA_FOLDER)] == DATA_FOLDER:
                folder = Path(distribution.locate_file(Path(*parts[:start + len(DATA_FOLDER)])))
                if folder.is_dir():
                    return folder
    raise InputError("robot", "name", PACKAGE, f"the installed {PACKAGE} "
                     f"{distribution.version} has no {'/'.join(DATA_FOLDER)} folder; "
                     f"reinstall it: pip install --force-reinstall {PACKAGE}")


def catalog_urdf(arm: CatalogArm) -> Path:
    """The URDF file of a catalog arm; InputError if the installed package lacks it."""
    path = data_folder() / arm.urdf
    if not path.is_file():
        raise InputError("robot", "name", arm.name, f"{arm.urdf} is missing from the installed "
                         f"{PACKAGE} ({data_folder()}); reinstall it")
    return path


def data_version() -> str:
    """The installed example-robot-data's version, for provenance."""
    from importlib import metadata

    return metadata.version(PACKAGE)
