"""Result folders written as a unit: staging, manifest, leftovers, umask, refusals."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from dlcc.errors import InputError
from dlcc.io.output import (
    MANIFEST,
    atomic_write,
    check_output_folder,
    result_folder_name,
    staged_folder,
    write_json,
)


def write_unit(out: Path, files: dict[str, str]) -> None:
    with staged_folder(out) as stage:
        for name, text in files.items():
            write_json(stage / name, {"text": text})


def contents(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


@pytest.fixture
def umask_027():
    previous = os.umask(0o027)
    yield
    os.umask(previous)


def test_folder_appears_complete_with_its_manifest(tmp_path):
    out = tmp_path / "run"
    write_unit(out, {"summary.json": "a", "capacity.json": "b"})
    assert sorted(p.name for p in out.iterdir()) == ["capacity.json", MANIFEST, "summary.json"]
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest == {"complete": True, "files": ["capacity.json", "summary.json"]}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging left


def test_files_and_folders_honour_the_umask(tmp_path, umask_027):
    out = tmp_path / "run"
    write_unit(out, {"summary.json": "a"})
    assert stat.S_IMODE(out.stat().st_mode) == 0o750
    for path in out.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o640, path
    single = atomic_write(tmp_path / "robot.xml", lambda temp: temp.write_text("<x/>"))
    assert stat.S_IMODE(single.stat().st_mode) == 0o640


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, RuntimeError])
def test_failure_while_writing_keeps_the_previous_folder_whole(tmp_path, interrupt):
    out = tmp_path / "run"
    write_unit(out, {"summary.json": "old", "timeseries.csv": "old"})
    before = contents(out)
    with pytest.raises(interrupt), staged_folder(out) as stage:
        write_json(stage / "summary.json", {"text": "new"})
        raise interrupt()
    assert contents(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_new_run_replaces_an_old_one_without_mixing(tmp_path):
    out = tmp_path / "run"
    write_unit(out, {"summary.json": "old", "old-only.json": "old"})
    write_unit(out, {"summary.json": "new"})
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "summary.json"]
    assert "new" in (out / "summary.json").read_text()


def test_existing_folder_not_written_by_dlcc_is_never_overwritten(tmp_path):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("precious")
    with pytest.raises(InputError) as caught:
        write_unit(mine, {"summary.json": "x"})
    assert caught.value.field == "--out" and "not written by dlcc" in caught.value.rule
    assert contents(mine) == {"chapter1.tex": "precious"}
    empty = tmp_path / "empty"
    empty.mkdir()
    write_unit(empty, {"summary.json": "x"})  # an empty folder is fine
    assert (empty / MANIFEST).is_file()


def test_existing_file_as_output_folder_is_refused(tmp_path):
    target = tmp_path / "notes.txt"
    target.write_text("keep")
    with pytest.raises(InputError, match="is an existing file"):
        check_output_folder(target)
    with pytest.raises(InputError, match="is an existing file"):
        write_unit(target, {"summary.json": "x"})
    assert target.read_text() == "keep"


def test_single_file_onto_a_folder_is_refused_and_missing_folders_are_made(tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        atomic_write(tmp_path, lambda temp: temp.write_text("x"))
    made = atomic_write(tmp_path / "a" / "b" / "robot.xml", lambda temp: temp.write_text("x"))
    assert made.read_text() == "x"


KILLED_WRITER = """
import os, signal, sys
from pathlib import Path
from dlcc.io.output import atomic_write, staged_folder, write_json
out = Path(sys.argv[1])
if sys.argv[2] == "folder":
    with staged_folder(out) as stage:
        write_json(stage / "summary.json", {"text": "new"})
        (stage / "timeseries.csv").write_text("x" * 1_000_000)
        os.kill(os.getpid(), signal.SIGKILL)
else:
    def half(temp):
        temp.write_text("x" * 1_000_000)
        os.kill(os.getpid(), signal.SIGKILL)
    atomic_write(out, half)
"""


def run_killed(target: Path, kind: str) -> None:
    done = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(target), kind],
                          capture_output=True, timeout=60)
    assert done.returncode == -9, done.stderr.decode()


def test_sigkill_while_writing_a_folder_leaves_the_old_one_and_a_leftover_removed_later(
        tmp_path):
    out = tmp_path / "run"
    write_unit(out, {"summary.json": "old"})
    before = contents(out)
    run_killed(out, "folder")
    assert contents(out) == before  # the killed run changed nothing in the folder
    leftovers = [p for p in tmp_path.iterdir() if p.name != "run"]
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".run.dlcc-tmp-")
    write_unit(out, {"summary.json": "newer"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_sigkill_while_writing_a_file_leaves_a_leftover_the_next_write_removes(tmp_path):
    target = tmp_path / "robot.xml"
    target.write_text("old")
    run_killed(target, "file")
    assert target.read_text() == "old"
    assert len(list(tmp_path.iterdir())) == 2
    atomic_write(target, lambda temp: temp.write_text("new"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.xml"]


@pytest.mark.parametrize("name", ["../../../escaped", "a\0b", "/etc", ".hidden", "..", "",
                                  "x" * 5000, "a/b\\c:d"])
def test_result_folder_names_are_one_safe_component(name):
    folder = result_folder_name(name)
    assert folder and len(folder) <= 100
    assert "/" not in folder and "\0" not in folder and not folder.startswith(".")
    assert Path(folder).name == folder


def test_the_working_folder_or_its_parents_are_refused(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    for out in (Path("."), Path(".."), work):
        with pytest.raises(InputError, match="holds the working folder"):
            check_output_folder(out)


def test_a_result_folder_of_dlcc_0_1_is_replaced_but_not_a_foreign_one(tmp_path):
    """dlcc 0.1 wrote result folders without a manifest: those (only its file names, with
    its JSON record) may be replaced; a folder with anything else in it may not."""
    from dlcc.errors import InputError
    from dlcc.io.output import check_output_folder

    old = tmp_path / "old"
    old.mkdir()
    (old / "capacity.json").write_text("{}")
    (old / "capacity.png").write_bytes(b"png")
    check_output_folder(old)  # accepted
    (old / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not written by dlcc"):
        check_output_folder(old)
    pictures = tmp_path / "pictures"
    pictures.mkdir()
    (pictures / "capacity.png").write_bytes(b"png")  # dlcc's name, but no record of a run
    with pytest.raises(InputError, match="not written by dlcc"):
        check_output_folder(pictures)
