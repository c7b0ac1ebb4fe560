"""The generated-code cache loads only what dlcc built, for this arm (issue 27, item 1).

Each test has its own XDG_CACHE_HOME under tmp_path (never the user's cache), seeded with one
genuine twolink engine library built once for the module. A folder or library that is not
the user's, or is writable by others, is never loaded: "auto" falls back to the library
dynamics with one `note:` line, engine = "generated" exits 2 with one line. A library whose
SHA-256 is not the one recorded when dlcc built it (truncated, corrupted, another arm's) is
never dlopen'ed: it is rebuilt once, then used. The tests run as root (os.chown to nobody).
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import select
import shutil
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from stage_hook import STAGE_CAP_S

from dlcc.dynamics import generated
from dlcc.dynamics.generated import engine_library, record_path
from dlcc.dynamics.robot import Robot, load_robot
from dlcc.errors import GeneratedCacheUnusable, KernelUnavailable

DLCC = Path(sys.executable).parent / "dlcc"
NOBODY = 65534
GENUINE_MAX_ERROR_M = 8.3e-5  # twolink-ptp's max tool error on the genuine library (0.083 mm)
FALLBACK = "; running on Pinocchio's library dynamics instead"

pytestmark = pytest.mark.skipif(os.geteuid() != 0, reason="chown to nobody needs root")


def other_arm() -> Robot:
    """twolink with its first link 12.3 mm longer: another geometry, another library."""
    arm = load_robot("twolink")
    links = list(arm.description.links)
    links[0] = dataclasses.replace(links[0], a=links[0].a + 0.0123)
    return Robot(dataclasses.replace(arm.description, links=tuple(links)))


@pytest.fixture(scope="module")
def genuine(tmp_path_factory) -> Path:
    """A folder holding twolink's genuine engine library (.so, .sha256, .c) and another
    geometry's (other.so, other.sha256), each built once."""
    built = tmp_path_factory.mktemp("built")
    twolink = engine_library(load_robot("twolink"), cache=built)
    other = engine_library(other_arm(), cache=built)
    folder = tmp_path_factory.mktemp("genuine")
    for suffix in (".so", ".sha256", ".c"):
        shutil.copy(twolink.with_suffix(suffix), folder / f"twolink{suffix}")
    for suffix in (".so", ".sha256"):
        shutil.copy(other.with_suffix(suffix), folder / f"other{suffix}")
    (folder / "name").write_text(twolink.name)
    return folder


@pytest.fixture
def xdg(tmp_path, genuine, monkeypatch) -> Path:
    """An XDG_CACHE_HOME whose dlcc/generated folder (0700) holds twolink's genuine library."""
    home = tmp_path / "xdg"
    folder = home / "dlcc" / "generated"
    folder.mkdir(parents=True, mode=0o700)
    for level in (home, home / "dlcc", folder):
        level.chmod(0o700)
    for suffix in (".so", ".sha256", ".c"):
        shutil.copy(genuine / f"twolink{suffix}", library_of(home, genuine).with_suffix(suffix))
    monkeypatch.setenv("XDG_CACHE_HOME", str(home))
    return home


def library_of(home: Path, genuine: Path) -> Path:
    return home / "dlcc" / "generated" / (genuine / "name").read_text()


def simulate(home: Path, out: Path, *options: str, env: dict | None = None):
    """`dlcc simulate twolink-ptp --no-plots` with XDG_CACHE_HOME=home: (exit, stderr lines,
    max tool error m or None)."""
    environment = {**os.environ, "XDG_CACHE_HOME": str(home), **(env or {})}
    done = subprocess.run([str(DLCC), "simulate", "twolink-ptp", "--no-plots", *options,
                           "--out", str(out)], capture_output=True, text=True, timeout=300,
                          env=environment)
    summary = out / "summary.json"
    error = json.loads(summary.read_text())["max_error_m"] if summary.exists() else None
    return done.returncode, done.stderr.splitlines(), error


def notes(lines: list[str]) -> list[str]:
    return [line for line in lines if line.startswith("note:")]


def assert_genuine(library: Path, genuine: Path) -> None:
    """The library at its path is dlcc's build of twolink: the genuine bytes and record."""
    assert library.read_bytes() == (genuine / "twolink.so").read_bytes()
    assert record_path(library).read_bytes() == (genuine / "twolink.sha256").read_bytes()


def planted_library(folder: Path, marker: Path) -> Path:
    """A shared library whose constructor writes `marker` when it is loaded."""
    source = folder / "planted.c"
    source.write_text(textwrap.dedent(f"""
        #include <stdio.h>
        __attribute__((constructor)) static void planted(void) {{
            FILE* f = fopen({json.dumps(str(marker))}, "w");
            if (f) {{ fputs("ran", f); fclose(f); }}
        }}
    """))
    library = folder / "planted.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    return library


# -- trust: owner and mode ------------------------------------------------------------------
@pytest.mark.parametrize("how", ["nobody-777", "nobody", "777", "group-writable"])
def test_a_planted_library_is_never_loaded(xdg, genuine, tmp_path, how):
    """A foreign library at twolink's path (not the user's, or writable by others), with a
    constructor: refused before dlopen, its constructor never runs, the file is left alone."""
    marker = tmp_path / "constructor-ran"
    library = library_of(xdg, genuine)
    shutil.copy(planted_library(tmp_path, marker), library)
    if how.startswith("nobody"):
        os.chown(library, NOBODY, NOBODY)
    library.chmod({"nobody-777": 0o777, "nobody": 0o700, "777": 0o777,
                   "group-writable": 0o720}[how])
    with pytest.raises(GeneratedCacheUnusable, match=f"not trusted: {library} is "):
        engine_library(load_robot("twolink"))
    assert not marker.exists()
    assert library.read_bytes() == (tmp_path / "planted.so").read_bytes()  # left for the user


def test_a_planted_library_of_the_users_own_is_rebuilt_without_running_it(xdg, genuine,
                                                                           tmp_path):
    """Mode 0700, the user's, but not what dlcc recorded: hashed before dlopen, rebuilt."""
    marker = tmp_path / "constructor-ran"
    library = library_of(xdg, genuine)
    shutil.copy(planted_library(tmp_path, marker), library)
    library.chmod(0o700)
    assert engine_library(load_robot("twolink")) == library
    assert not marker.exists()
    assert_genuine(library, genuine)


def test_cli_planted_library_auto_notes_once_and_generated_exits_2(xdg, genuine, tmp_path):
    """Through `dlcc simulate`: auto runs (exit 0, the genuine result) with exactly one note,
    engine = "generated" exits 2 with one line; the constructor never runs."""
    marker = tmp_path / "constructor-ran"
    library = library_of(xdg, genuine)
    shutil.copy(planted_library(tmp_path, marker), library)
    os.chown(library, NOBODY, NOBODY)
    library.chmod(0o777)
    status, lines, error = simulate(xdg, tmp_path / "auto")
    reason = (f"the generated-code cache is not trusted: {library} is owned by uid {NOBODY}, "
              "not by you (uid 0), so dlcc loads no code from it (a cache folder and its "
              "libraries must be yours and writable by no one else; fix it with chmod/chown, "
              "remove it, or set XDG_CACHE_HOME to a folder of yours)")
    assert status == 0, lines
    assert notes(lines) == [f"note: {reason}{FALLBACK}"]
    assert error == pytest.approx(GENUINE_MAX_ERROR_M, rel=0.02)
    status, lines, error = simulate(xdg, tmp_path / "explicit", "--set", "engine=generated")
    assert (status, lines, error) == (2, [f"dlcc: error: {reason}"], None)
    assert not marker.exists()


@pytest.mark.parametrize("level", ["dlcc", "generated"])
@pytest.mark.parametrize("how", ["777", "nobody"])
def test_an_untrusted_cache_folder_is_not_loaded_from(xdg, genuine, level, how):
    folder = xdg / "dlcc" if level == "dlcc" else xdg / "dlcc" / "generated"
    if how == "777":
        folder.chmod(0o777)
    else:
        os.chown(folder, NOBODY, NOBODY)
    with pytest.raises(GeneratedCacheUnusable, match=f"not trusted: {folder} is "):
        engine_library(load_robot("twolink"))
    assert issubclass(GeneratedCacheUnusable, KernelUnavailable)  # a study stops on it


def test_a_writable_folder_above_the_cache_is_refused_unless_sticky(xdg, genuine):
    xdg.chmod(0o777)
    with pytest.raises(GeneratedCacheUnusable, match="above the cache folder, is writable"):
        engine_library(load_robot("twolink"))
    xdg.chmod(0o1777)  # sticky, as /tmp: no one else can rename the user's folder in it
    assert engine_library(load_robot("twolink")) == library_of(xdg, genuine)


def test_under_umask_000_the_cache_is_private(tmp_path, monkeypatch):
    """A first build under umask 000: every folder dlcc makes 0700, the library 0700, its
    record, source and lock 0600."""
    home = tmp_path / "fresh"
    monkeypatch.setenv("XDG_CACHE_HOME", str(home))
    previous = os.umask(0)
    try:
        library = engine_library(load_robot("twolink"))
    finally:
        os.umask(previous)
    modes = {path.relative_to(home).as_posix(): stat.S_IMODE(path.stat().st_mode)
             for path in (home, home / "dlcc", *sorted(home.rglob("*")))}
    assert modes == {".": 0o700, "dlcc": 0o700, "dlcc/generated": 0o700,
                     f"dlcc/generated/{library.stem}.c": 0o600,
                     f"dlcc/generated/{library.stem}.lock": 0o600,
                     f"dlcc/generated/{library.name}": 0o700,
                     f"dlcc/generated/{library.stem}.sha256": 0o600}


# -- integrity: the SHA-256 record and the identity symbols -----------------------------------
@pytest.mark.parametrize("with_record", [False, True], ids=["library", "library and record"])
def test_another_geometrys_library_is_rebuilt_and_the_run_is_right(xdg, genuine, tmp_path,
                                                                  with_record):
    """Another arm's library copied under twolink's name (alone: its SHA-256 is not the
    record; with its record: its dlcc_library_key is not twolink's): rebuilt, and the run
    gives the genuine library's error (0.083 mm, not 0.3 m)."""
    library = library_of(xdg, genuine)
    shutil.copy(genuine / "other.so", library)
    if with_record:
        shutil.copy(genuine / "other.sha256", record_path(library))
    status, lines, error = simulate(xdg, tmp_path / "run", "--set", "engine=generated")
    assert (status, notes(lines)) == (0, []), lines
    assert error == pytest.approx(GENUINE_MAX_ERROR_M, rel=0.02)
    assert_genuine(library, genuine)


@pytest.mark.parametrize("size", [0, 100, 4096, "half"])
def test_a_truncated_library_is_rebuilt_not_a_sigbus(xdg, genuine, tmp_path, size):
    library = library_of(xdg, genuine)
    data = library.read_bytes()
    library.write_bytes(data[:len(data) // 2 if size == "half" else size])
    status, lines, error = simulate(xdg, tmp_path / "run", "--set", "engine=generated")
    assert (status, notes(lines)) == (0, []), lines
    assert error == pytest.approx(GENUINE_MAX_ERROR_M, rel=0.02)
    assert_genuine(library, genuine)


def test_a_corrupt_library_is_rebuilt_once_and_then_found(xdg, genuine):
    library = library_of(xdg, genuine)
    data = bytearray(library.read_bytes())
    data[len(data) // 3:len(data) // 3 + 64] = os.urandom(64)
    library.write_bytes(bytes(data))
    assert engine_library(load_robot("twolink")) == library
    assert_genuine(library, genuine)
    built = library.stat().st_mtime_ns
    generated._ENGINE_LIBRARIES.clear()  # a fresh look, as another process has
    assert engine_library(load_robot("twolink")) == library
    assert library.stat().st_mtime_ns == built  # found, not rebuilt again


def test_a_library_still_damaged_after_one_rebuild_falls_back(xdg, genuine, tmp_path):
    """A compiler that writes junk: the corrupt library is rebuilt once (one compiler run),
    the junk is refused at load; auto notes it and runs on the library dynamics, generated
    exits 2 with one line."""
    library = library_of(xdg, genuine)
    library.write_bytes(b"\x7fELF junk")
    calls = tmp_path / "calls"
    junk = tmp_path / "junk-cc"
    junk.write_text('#!/bin/sh\necho run >> "$CALLS"\nwhile [ "$1" != "-o" ]; do shift; done\n'
                    'echo junk > "$2"\n')
    junk.chmod(0o755)
    env = {"CC": str(junk), "CALLS": str(calls)}
    status, lines, error = simulate(xdg, tmp_path / "auto", env=env)
    assert status == 0 and len(notes(lines)) == 1, lines
    assert "even after rebuilding it" in notes(lines)[0] and notes(lines)[0].endswith(FALLBACK)
    assert error == pytest.approx(GENUINE_MAX_ERROR_M, rel=0.02)
    assert calls.read_text() == "run\n"  # rebuilt once per run, not once per model or step
    status, lines, _ = simulate(xdg, tmp_path / "explicit", "--set", "engine=generated",
                                env=env)
    assert status == 2 and len(lines) == 1 and lines[0].startswith("dlcc: error: "), lines


def test_a_library_without_a_record_is_rebuilt(xdg, genuine):
    """A library from before records (or a record lost): never loaded unverified."""
    library = library_of(xdg, genuine)
    record_path(library).unlink()
    shutil.copy(genuine / "other.so", library)  # what it is cannot be told without loading
    assert engine_library(load_robot("twolink")) == library
    assert_genuine(library, genuine)


def test_the_library_carries_its_key_and_dlccs_version(genuine):
    import ctypes

    handle = ctypes.CDLL(str(genuine / "twolink.so"))
    key = ctypes.string_at(ctypes.addressof(ctypes.c_char.in_dll(handle, "dlcc_library_key")))
    version = ctypes.string_at(ctypes.addressof(ctypes.c_char.in_dll(handle, "dlcc_version")))
    assert key.decode() == generated._library_key(
        generated.geometry_key(load_robot("twolink"), generated.ZERO_BELOW),
        generated.PARAMETRIC_FUNCTIONS, True)  # the default: built for this CPU
    assert (genuine / "name").read_text() == f"dynamics-{key.decode()[:40]}.so"
    assert version.decode() == generated._dlcc_version() != "unknown"


def test_the_versions_in_the_key_are_the_metadatas_read_without_importlib_metadata():
    """dlcc's version comes from the compiled kernel (baked in from pyproject.toml by the
    build), CasADi's from its dist-info beside the package: the metadata's own strings, and a
    process naming a library imports neither importlib.metadata (15 ms) nor CasADi (0.4 s)."""
    from importlib import metadata

    assert generated._dlcc_version() == metadata.version("dlcc")
    assert generated._casadi_version() == metadata.version("casadi")
    code = textwrap.dedent("""
        import sys
        from dlcc.dynamics import generated
        from dlcc.dynamics.robot import load_robot
        key = generated._library_key(generated.geometry_key(load_robot("twolink"), 1e-12),
                                     generated.PARAMETRIC_FUNCTIONS, True)
        print(len(key), generated._dlcc_version(), generated._casadi_version(),
              "importlib.metadata" in sys.modules, "casadi" in sys.modules)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.split() == ["64", metadata.version("dlcc"), metadata.version("casadi"),
                                   "False", "False"]


@pytest.mark.parametrize("which", ["_dlcc_version", "_casadi_version"])
def test_the_key_changes_with_dlccs_and_casadis_version(monkeypatch, which):
    """Another release of either names another library (generated again)."""
    def key() -> str:
        generated._library_key.cache_clear()
        return generated._library_key("geometry", generated.PARAMETRIC_FUNCTIONS, True)

    before, version = key(), getattr(generated, which)()
    monkeypatch.setattr(generated, which, lambda: version + ".post1")
    try:
        assert key() != before
    finally:
        monkeypatch.undo()
        assert key() == before


def test_a_casadi_version_is_read_only_from_a_single_record_beside_the_package(tmp_path):
    """The Version field of the one casadi dist-info beside the package (its header only);
    two records (a botched upgrade) or none: None, and the metadata's version is taken."""
    package = tmp_path / "casadi"
    package.mkdir()
    assert generated._version_beside(package) is None
    for version in ("1.0", "2.0"):
        (tmp_path / f"casadi-{version}.dist-info").mkdir()
        (tmp_path / f"casadi-{version}.dist-info" / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: casadi\nVersion: {version}\n\nVersion: 9\n")
    assert generated._version_beside(package) is None
    shutil.rmtree(tmp_path / "casadi-2.0.dist-info")
    assert generated._version_beside(package) == "1.0"
    (tmp_path / "casadi-1.0.dist-info" / "METADATA").write_text("Name: casadi\n\nVersion: 9\n")
    assert generated._version_beside(package) is None


def test_a_file_changed_after_verification_is_verified_again(xdg, genuine):
    """In one process: the verified path is remembered with the file's signature; a file
    replaced since is checked again (here: rebuilt)."""
    library = library_of(xdg, genuine)
    assert engine_library(load_robot("twolink")) == library
    fresh = library.with_name("copy")
    shutil.copy(genuine / "other.so", fresh)
    os.replace(fresh, library)
    assert engine_library(load_robot("twolink")) == library
    assert_genuine(library, genuine)


# -- an unusable cache folder -----------------------------------------------------------------
@pytest.mark.parametrize("kind", ["file", "proc"])
def test_an_unusable_cache_folder_falls_back_with_one_note(tmp_path, kind):
    if kind == "file":
        home = tmp_path / "a-file"
        home.write_text("not a folder\n")
        reason = "Not a directory"
    else:
        home = Path("/proc")
        reason = "No such file or directory"
    prefix = f"the generated-code cache folder {home}/dlcc/generated cannot be used: {reason}"
    status, lines, error = simulate(home, tmp_path / "auto")
    assert status == 0, lines
    assert len(notes(lines)) == 1 and notes(lines)[0].startswith(f"note: {prefix}"), lines
    assert notes(lines)[0].endswith(FALLBACK)
    assert error == pytest.approx(GENUINE_MAX_ERROR_M, rel=0.02)
    status, lines, _ = simulate(home, tmp_path / "explicit", "--set", "engine=generated")
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"dlcc: error: {prefix}") and "Errno" not in lines[0]


def test_the_python_api_raises_the_dlcc_error(monkeypatch):
    from test_generated_engine import spec_of

    from dlcc.simulation.kernel import run_compiled

    monkeypatch.setenv("XDG_CACHE_HOME", "/proc")
    spec = spec_of("twolink-ptp", "fl")
    with pytest.raises(GeneratedCacheUnusable, match="/proc/dlcc/generated cannot be used"):
        run_compiled(spec, dynamics="generated")
    np.testing.assert_array_equal(run_compiled(spec, dynamics="auto").q, run_compiled(spec).q)


# -- leftovers of interrupted builds ----------------------------------------------------------
def test_a_build_killed_mid_way_leaves_nothing_after_the_next(tmp_path):
    """kill -9 of a first-use build while its compiler runs leaves its .generate-* folder;
    the next build removes it, but not the live folder of another library's build (whose
    lock is held)."""
    home = tmp_path / "xdg"
    started = tmp_path / "compiler-started"  # a FIFO the compiler writes a line to
    os.mkfifo(started)
    hanging = tmp_path / "hanging-cc"
    hanging.write_text(f'#!/bin/sh\necho started > "{started}"\nexec sleep infinity\n')
    hanging.chmod(0o755)
    code = ("from dlcc.dynamics.robot import load_robot\n"
            "from dlcc.dynamics.generated import engine_library\n"
            "engine_library(load_robot('twolink'))\n")
    env = {**os.environ, "XDG_CACHE_HOME": str(home), "CC": str(hanging)}
    build = subprocess.Popen([sys.executable, "-c", code], env=env, start_new_session=True,
                             stderr=subprocess.DEVNULL)
    # read-write: the open does not wait for the writer; select wakes when the line comes
    reader = os.open(started, os.O_RDWR | os.O_NONBLOCK)
    deadline = time.monotonic() + STAGE_CAP_S  # against a hang, not a timing relied on
    try:
        while not select.select([reader], [], [], 0.5)[0]:  # the build reaches its compiler
            assert build.poll() is None, "the build ended before compiling"
            assert time.monotonic() < deadline, "the build never reached its compiler"
    finally:
        os.close(reader)
        os.killpg(build.pid, signal.SIGKILL)
        build.wait()
    folder = home / "dlcc" / "generated"
    left = [p.name for p in folder.glob(".generate-*")]
    assert len(left) == 1, left
    # another library's build, live: its lock held (here by this process)
    live_stem = "dynamics-" + "0" * 40
    live = folder / f".generate-{live_stem}-live"
    live.mkdir()
    dead = folder / f".generate-dynamics-{'1' * 40}-dead"  # its builder is gone
    dead.mkdir()
    with open(folder / f"{live_stem}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        env.pop("CC")
        subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
    assert sorted(p.name for p in folder.glob(".generate-*")) == [live.name]
