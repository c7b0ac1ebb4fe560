"""Generated dynamics: CasADi's C code of the symbolic RNEA and ABA, compiled at first use.

`generated_dynamics(robot)` takes the robot's `symbolic_dynamics` (Pinocchio's RNEA and ABA on
casadi::SX, the payload p an input), has CasADi's code generator write them as straight-line
C, compiles that with the system C compiler into a shared library in the user's cache folder,
and loads it. By default it is built for the CPU it runs on (-O3 -march=native, fused
multiply-add allowed: results agree with the portable build to round-off, not bit for bit);
DLCC_GENERATED_NATIVE=0 (or native=False) gives the portable build (-O3 -ffp-contract=off: the
baseline instruction set, no fused multiply-add, as in Pinocchio's wheel). The library is named
by a hash of everything that makes it: the model archive, tool frame and `zero_below` (the
symbolic build's key), the CasADi and dlcc releases (their metadata's, read without
importlib.metadata: the kernel's build carries dlcc's, CasADi's dist-info its own), the
flags, the platform and, for the native build, the CPU's feature flags; a later call, in
this process or another, loads it again without compiling. Concurrent workers are safe:
one holds a file lock while it compiles, into a temporary folder renamed into place, and the
others then load the finished library.

Cache folder: $XDG_CACHE_HOME/dlcc/generated, or ~/.cache/dlcc/generated. Compiler: $CC if
set, else the first of cc, gcc, clang on PATH; none raises `dlcc.errors.CompilerUnavailable`
saying what to install, as does a failed compilation (with the compiler's message).

What is loaded from the cache (a library's constructors run at dlopen, so every check on a
file comes before anything loads it: ctypes, casadi.external or the kernel's dlopen):
- Trust, as ssh treats a key: the folders dlcc makes are 0700 whatever the umask, libraries
  0700, their records, sources and locks 0600. The cache folder (and, for the default one,
  dlcc's folder above it) must be the user's and writable by no one else; every folder above
  (as written and resolved) the user's or root's and writable by no one else unless sticky
  (/tmp); a library and its record regular files of the user's writable by no one else.
  Otherwise nothing is loaded: `GeneratedCacheUnusable`, which the compiled loop's "auto"
  turns into one `note:` line and the library dynamics (engine = "generated": exit 2).
  Such a file is left for the user to look at; dlcc neither loads nor replaces it.
- Integrity: beside each library, `.sha256` records its SHA-256, written when dlcc built it
  (renamed into place just before the library). The file's hash must match before it is
  loaded; once loaded, its exported `dlcc_library_key` and `dlcc_version` (a small C source
  compiled in beside CasADi's) must be this library's key and this dlcc's release. A missing
  record, another hash (truncated, corrupt, replaced), an unloadable file or another key is
  rebuilt once, under the lock, then checked again; still wrong: `GeneratedCacheUnusable`.
- An unusable folder (XDG_CACHE_HOME a file, /proc, read-only, full) is also
  `GeneratedCacheUnusable`, never a bare OSError.
- Leftovers: a build's temporaries all live in one `.generate-<library>-*` folder. A build,
  holding its library's lock, removes that library's leftover folders (no live build of it
  can exist) and another library's only where no process holds that library's lock (flock
  dies with its holder, whatever its PID or PID namespace); unnamed ones of older releases
  once older than LEGACY_STALE_S.
In one process a verified engine library is remembered with its file's signature (inode,
size, time, owner, mode), so a file changed since is verified again.

The library has CasADi's C interface for each of its two functions, `rnea` (inputs q, v, a,
p; output tau) and `aba` (inputs q, v, tau, p; output a), all dense float64 columns:

    int aba(const double** arg, double** res, long long* iw, double* w, int mem);
    int aba_work(long long* sz_arg, long long* sz_res, long long* sz_iw, long long* sz_w);

(the same for rnea; arg holds sz_arg pointers, the first four the inputs; res sz_res, the
first the output; w sz_w doubles of scratch; 0 is success). Reentrant: each thread its own w.
An engine library (engine_library) also has `dlcc_tool_positions(q, rows, nq, out)`: its
`tool_position` on each of `rows` rows of q (row-major), into out (rows, 3); 0 is success.
"""

from __future__ import annotations

import _ctypes
import ctypes
import errno
import fcntl
import functools
import hashlib
import importlib.util
import json
import os
import platform
import re
import shlex
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dlcc.dynamics.parameters import PARAMETRIC_FUNCTIONS, geometry_key
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import CompilerUnavailable, GeneratedCacheUnusable, InputError

if TYPE_CHECKING:  # CasADi (0.4 s to import) only where code is generated or called through it
    import casadi

    from dlcc.dynamics.symbolic import ParametricDynamics, SymbolicDynamics

LAYOUT = 3  # of the generated library (functions, names, flags, symbols): part of its hash
FLAGS = ("-O3", "-fPIC", "-shared")
NATIVE_FLAGS = ("-march=native",)  # this CPU's instructions; fused multiply-add allowed
PORTABLE_FLAGS = ("-ffp-contract=off",)  # the baseline instructions, no fused multiply-add
# "1" (the default): libraries built for this CPU; "0": the portable build
NATIVE_VARIABLE = "DLCC_GENERATED_NATIVE"
LIBRARIES = ("-lm",)  # sin, cos, sincos: loadable also where the process has no libm loaded
FUNCTIONS = ("rnea", "aba")
ZERO_BELOW = 1e-12  # generated_dynamics' default: placement entries below it are round-off
RECORD_SUFFIX = ".sha256"  # beside each library: its SHA-256, written when dlcc built it
RECORD_BYTES = 4096  # more than a record holds: a larger file is not read further
TEMPORARY_PREFIX = ".generate-"  # a build's temporary folder: this, the library's stem, -
_TEMPORARY_NAME = re.compile(r"\.generate-(dynamics-[0-9a-f]{40})-")
LEGACY_STALE_S = 3600.0  # an unnamed temporary folder (dlcc before LAYOUT 2) older: removed

# an engine library's batch of tool positions (its `tool_position` row by row, in C)
BATCH_SOURCE = r"""
#include <stdlib.h>
#ifndef casadi_int
#define casadi_int long long int
#endif
int tool_position(const double** arg, double** res, casadi_int* iw, double* w, int mem);
int tool_position_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                       casadi_int* sz_w);
const casadi_int* tool_position_sparsity_in(casadi_int i);

int dlcc_tool_positions(const double* q, long long rows, long long nq, double* out) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  if (tool_position_work(&sz_arg, &sz_res, &sz_iw, &sz_w) != 0) return 1;
  if (tool_position_sparsity_in(0)[0] != nq) return 2;
  const double** arg = malloc(sizeof(double*) * (size_t)(sz_arg > 1 ? sz_arg : 1));
  double** res = malloc(sizeof(double*) * (size_t)(sz_res > 1 ? sz_res : 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (size_t)(sz_iw > 1 ? sz_iw : 1));
  double* w = malloc(sizeof(double) * (size_t)(sz_w > 1 ? sz_w : 1));
  int status = arg && res && iw && w ? 0 : 3;
  for (long long i = 0; status == 0 && i < rows; ++i) {
    arg[0] = q + i * nq;
    res[0] = out + 3 * i;
    status = tool_position(arg, res, iw, w, 0) != 0 ? 4 : 0;
  }
  free(arg); free(res); free(iw); free(w);
  return status;
}
"""

_LOADED: dict[Path, GeneratedDynamics] = {}
_LOADED_LOCK = threading.Lock()
# engine libraries verified in this process: (key, cache, XDG_CACHE_HOME, HOME) -> (path, the
# file's signature when verified); and those still damaged after a rebuild -> the error
_ENGINE_LIBRARIES: dict[tuple, tuple[Path, tuple | None]] = {}
_ENGINE_FAILURES: dict[tuple, GeneratedCacheUnusable] = {}


def cache_folder() -> Path:
    """$XDG_CACHE_HOME/dlcc/generated, or ~/.cache/dlcc/generated (XDG: a relative
    XDG_CACHE_HOME is ignored)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):
        base = os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "dlcc" / "generated"


def find_compiler() -> list[str]:
    """The C compiler command: $CC (may carry flags), else cc, gcc or clang from PATH."""
    configured = os.environ.get("CC", "").strip()
    if configured:
        command = shlex.split(configured)
        if shutil.which(command[0]) is None:
            raise CompilerUnavailable(
                f"dlcc's generated dynamics compile C code at first use, but the compiler in "
                f"CC ({configured!r}) was not found; set CC to an installed C compiler or "
                "unset it to use cc, gcc or clang from PATH")
        return command
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found is not None:
            return [found]
    raise CompilerUnavailable(
        "dlcc's generated dynamics compile C code at first use and need a C compiler, but none "
        "was found (CC is unset and there is no cc, gcc or clang on PATH). Install one, e.g. "
        "'apt-get install gcc' (Debian/Ubuntu), 'dnf install gcc' (Fedora) or "
        "'xcode-select --install' (macOS), or use the library dynamics")


def _cpu_signature() -> str:
    """What -march=native compiles for: the CPU's feature flags (Linux), else its name."""
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith(("flags", "Features")):
                    return " ".join(sorted(line.split(":", 1)[1].split()))
    except OSError:
        pass
    return platform.processor() or platform.machine()


def native_default() -> bool:
    """Whether generated libraries are built for this CPU by default: yes, unless
    DLCC_GENERATED_NATIVE=0 asks for the portable build (InputError for another value)."""
    value = os.environ.get(NATIVE_VARIABLE, "1").strip()
    if value not in ("0", "1"):
        raise InputError("environment", NATIVE_VARIABLE, value, "must be 1 (build the "
                         "generated dynamics for this CPU, the default) or 0 (the portable "
                         "build)")
    return value == "1"


def _native(native: bool | None) -> bool:
    return native_default() if native is None else bool(native)


def build_flags(native: bool | None = None) -> tuple[str, ...]:
    """The compiler flags of a generated library: for this CPU or portable (None: the
    default, native_default())."""
    return FLAGS + (NATIVE_FLAGS if _native(native) else PORTABLE_FLAGS)


def library_key(symbolic: SymbolicDynamics | ParametricDynamics,
                native: bool | None = None) -> str:
    """The hash naming the library of `symbolic` built for this CPU or portable (None: the
    default, native_default())."""
    return _library_key(symbolic.key, getattr(symbolic, "FUNCTIONS", FUNCTIONS),
                        _native(native))


@functools.cache
def _casadi_version() -> str:
    """The installed CasADi release, read neither by importing it (0.4 s) nor through
    importlib.metadata (15 ms with its import): the Version of the one casadi dist-info
    beside the casadi package Python imports (a wheel installs both into one folder); the
    metadata's where there is no such single record."""
    spec = importlib.util.find_spec("casadi")
    if spec is not None and spec.submodule_search_locations:
        version = _version_beside(Path(next(iter(spec.submodule_search_locations))))
        if version is not None:
            return version
    from importlib import metadata

    return metadata.version("casadi")


def _version_beside(package: Path) -> str | None:
    """The Version field of the one `<package>-*.dist-info` record in the folder holding the
    package (symbolic links resolved), from its METADATA's header (before the first blank
    line); None where there is no such record, more than one, or no Version in it."""
    package = package.resolve()
    records = list(package.parent.glob(f"{package.name}-*.dist-info"))
    if len(records) != 1:
        return None
    try:
        with open(records[0] / "METADATA", encoding="utf-8") as record:
            for line in record:
                if not line.strip():
                    break
                name, _, value = line.partition(":")
                if name.strip().lower() == "version":
                    return value.strip()
    except (OSError, UnicodeDecodeError):
        pass
    return None


@functools.cache
def _dlcc_version() -> str:
    """dlcc's release (carried by every library it builds): `dlcc.__version__`, read with the
    compiled kernel loaded (the version it was built as, pyproject.toml's, baked in by the
    build: see CMakeLists.txt), which spares importlib.metadata's 15 ms."""
    try:
        import pinocchio  # noqa: F401 (loads libpinocchio before the module that links it)

        from dlcc import _kernel  # noqa: F401 (loaded: dlcc.__version__ reads it)
    except ImportError:  # no kernel: the metadata's
        pass
    from dlcc import __version__

    return __version__


@functools.cache
def _library_key(build_key: str, functions: tuple[str, ...], native: bool) -> str:
    flags = build_flags(native)
    parts = [f"layout {LAYOUT}", build_key, "functions " + " ".join(functions),
             "libraries " + " ".join(LIBRARIES),
             f"casadi {_casadi_version()}", f"dlcc {_dlcc_version()}",
             "flags " + " ".join(flags), f"{sys.platform} {platform.machine()}"]
    if native:
        parts.append("cpu " + _cpu_signature())
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


class _Direct:
    """A ctypes caller of one generated function: numbers in, a (dof,) float array out.

    Each thread has its own input, output and scratch buffers, their pointers set once; a call
    copies the inputs in, runs the function and copies the output out."""

    def __init__(self, library: ctypes.CDLL, name: str, sizes: tuple[int, ...], dof: int):
        self.name, self.sizes, self.dof = name, sizes, dof
        self._function = getattr(library, name)
        self._function.restype = ctypes.c_int
        work = getattr(library, f"{name}_work")
        work.restype = ctypes.c_int
        counts = [ctypes.c_longlong() for _ in range(4)]
        if work(*(ctypes.byref(c) for c in counts)) != 0:
            raise RuntimeError(f"{name}_work failed")
        self._counts = [c.value for c in counts]  # sz_arg, sz_res, sz_iw, sz_w
        self._local = threading.local()

    def _buffers(self):
        sz_arg, sz_res, sz_iw, sz_w = self._counts
        inputs = [np.zeros(size) for size in self.sizes]
        out, iw, w = np.zeros(self.dof), np.zeros(max(sz_iw, 1), np.int64), np.zeros(max(sz_w, 1))
        args = (ctypes.c_void_p * max(sz_arg, len(inputs)))(*(x.ctypes.data for x in inputs))
        results = (ctypes.c_void_p * max(sz_res, 1))(out.ctypes.data)
        call = (args, results, ctypes.c_void_p(iw.ctypes.data), ctypes.c_void_p(w.ctypes.data),
                ctypes.c_int(0))
        buffers = (inputs, out, call, (iw, w))  # the arrays stay alive with their pointers
        self._local.buffers = buffers
        return buffers

    def __call__(self, *inputs) -> np.ndarray:
        try:
            buffers, out, call, _ = self._local.buffers
        except AttributeError:
            buffers, out, call, _ = self._buffers()
        try:
            for buffer, value in zip(buffers, inputs, strict=True):
                if len(value) != len(buffer):
                    raise ValueError
                buffer[:] = value
        except (TypeError, ValueError):
            raise ValueError(f"{self.name} takes {len(buffers)} vectors of "
                             f"{', '.join(str(b.size) for b in buffers)} numbers, got shapes "
                             f"{', '.join(str(np.shape(x)) for x in inputs)}") from None
        status = self._function(*call)
        if status != 0:
            raise RuntimeError(f"generated {self.name} returned {status}")
        return out.copy()


@dataclass(frozen=True)
class GeneratedDynamics:
    """The compiled library of an arm's symbolic RNEA and ABA.

    rnea, aba: the library's functions as `casadi.Function`s (`casadi.external`), usable
        wherever the symbolic ones are (numbers in, a DM out);
    inverse_dynamics(q, v, a, p), forward_dynamics(q, v, tau, p): the same called directly
        (ctypes), numbers in, a (dof,) float array out;
    library: the shared library's path (its C source beside it, .c), for a compiled caller.
    Pickles as its recipe: unpickled elsewhere it loads (or compiles) the same library there.
    """

    rnea: casadi.Function
    aba: casadi.Function
    dof: int
    library: Path
    key: str
    native: bool
    symbolic: SymbolicDynamics
    build_seconds: float | None  # spent generating and compiling it; None: found compiled
    cache: Path | None  # the folder asked for; None: the user's cache folder, wherever loaded
    _direct: dict = field(repr=False, compare=False)

    def inverse_dynamics(self, q, v, a, p) -> np.ndarray:
        """Joint torques (N m) by the generated RNEA."""
        return self._direct["rnea"](q, v, a, p)

    def forward_dynamics(self, q, v, tau, p) -> np.ndarray:
        """Joint accelerations (rad/s^2) by the generated ABA."""
        return self._direct["aba"](q, v, tau, p)

    def __reduce__(self):
        return compile_dynamics, (self.symbolic, self.native, self.cache)


# -- the cache's trust rules -------------------------------------------------------------------
def _shown(path: Path | str) -> str:
    """A path for a one-line message (a newline in a name cannot split the line)."""
    return str(path).replace("\n", "\\n")


def _untrusted(problem: str) -> GeneratedCacheUnusable:
    return GeneratedCacheUnusable(
        f"the generated-code cache is not trusted: {problem}, so dlcc loads no code from it "
        "(a cache folder and its libraries must be yours and writable by no one else; fix it "
        "with chmod/chown, remove it, or set XDG_CACHE_HOME to a folder of yours)")


def _unusable(folder: Path, exc: OSError) -> GeneratedCacheUnusable:
    reason = exc.strerror or type(exc).__name__
    where = f" ({_shown(exc.filename)})" if exc.filename else ""
    return GeneratedCacheUnusable(
        f"the generated-code cache folder {_shown(folder)} cannot be used: {reason}{where} "
        "(set XDG_CACHE_HOME to a writable folder of yours)")


def _private_folders(folder: Path, cache: Path | str | None) -> tuple[Path, ...]:
    """The folders that must be the user's own (strictly): the cache folder and, for the
    default one, dlcc's folder above it."""
    return (folder, folder.parent) if cache is None else (folder,)


def _make_private(folders: tuple[Path, ...]) -> None:
    """Create the missing levels of the cache folder, each 0700 whatever the umask."""
    folder = folders[0]
    missing = []
    for level in (folder, *folder.parents):
        if os.path.lexists(level):
            break
        missing.append(level)
    for level in reversed(missing):
        try:
            os.mkdir(level, 0o700)
        except FileExistsError:  # a concurrent worker made it: checked as found
            continue
        os.chmod(level, 0o700)  # mkdir's mode is masked by the umask


def _check_folders(folders: tuple[Path, ...]) -> None:
    """Raise GeneratedCacheUnusable unless the private folders are the user's and writable by
    no one else, and every folder above them (as written and resolved) is the user's or
    root's and writable by no one else, or sticky (/tmp): as ssh treats a key's folders."""
    user = os.geteuid()
    for level in folders:
        info = os.lstat(level)
        if stat.S_ISLNK(info.st_mode):
            info = os.stat(level)
        if not stat.S_ISDIR(info.st_mode):
            raise GeneratedCacheUnusable(f"the generated-code cache folder {_shown(level)} is "
                                         "not a folder (set XDG_CACHE_HOME to a folder of "
                                         "yours)")
        if info.st_uid != user:
            raise _untrusted(f"{_shown(level)} is owned by uid {info.st_uid}, not by you "
                             f"(uid {user})")
        if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            raise _untrusted(f"{_shown(level)} is writable by its group or others (mode "
                             f"{stat.S_IMODE(info.st_mode):04o})")
    above = [*folders[-1].parents, *folders[0].resolve().parents]
    for level in dict.fromkeys(above):
        info = os.stat(level)
        if info.st_uid not in (user, 0):
            raise _untrusted(f"{_shown(level)}, above the cache folder, is owned by uid "
                             f"{info.st_uid}, neither you (uid {user}) nor root")
        if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not info.st_mode & stat.S_ISVTX:
            raise _untrusted(f"{_shown(level)}, above the cache folder, is writable by its "
                             f"group or others (mode {stat.S_IMODE(info.st_mode):04o})")


def _prepare(folders: tuple[Path, ...]) -> None:
    """The cache folder made (0700) and checked (see _check_folders); GeneratedCacheUnusable
    where it cannot be used or trusted, never a bare OSError."""
    try:
        _make_private(folders)
        _check_folders(folders)
    except OSError as exc:
        raise _unusable(folders[0], exc) from None


def _open_owned(path: Path):
    """`path` opened for reading without following a link or blocking on a FIFO, checked to
    be a regular file of the user's writable by no one else (else GeneratedCacheUnusable);
    None where it does not exist."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise _untrusted(f"{_shown(path)} is a symbolic link") from None
        raise _unusable(path.parent, exc) from None
    file = os.fdopen(fd, "rb")
    info = os.fstat(fd)
    problem = ("is not a regular file" if not stat.S_ISREG(info.st_mode)
               else f"is owned by uid {info.st_uid}, not by you (uid {os.geteuid()})"
               if info.st_uid != os.geteuid()
               else f"is writable by its group or others (mode {stat.S_IMODE(info.st_mode):04o})"
               if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH) else "")
    if problem:
        file.close()
        raise _untrusted(f"{_shown(path)} {problem}")
    return file


def record_path(library: Path) -> Path:
    """Where the SHA-256 of `library`, written when dlcc built it, is recorded."""
    return library.with_suffix(RECORD_SUFFIX)


def _inspect(library: Path) -> tuple[str | None, str | None]:
    """What is wrong with the library before it may be loaded: (None, its SHA-256) when its
    SHA-256 is the one recorded when dlcc built it, else (the problem, its SHA-256 or None).
    Raises GeneratedCacheUnusable where the library or its record is not the user's, or
    writable by others. Nothing is loaded: no code of the file runs."""
    file = _open_owned(library)
    if file is None:
        return "does not exist", None
    with file:
        try:
            digest = hashlib.file_digest(file, "sha256").hexdigest()
        except OSError as exc:
            return f"cannot be read ({exc.strerror})", None
    record = _open_owned(record_path(library))
    if record is None:
        return "has no SHA-256 record", digest
    with record:
        try:
            recorded = record.read(RECORD_BYTES).split(maxsplit=1)
        except OSError as exc:
            return f"has an unreadable SHA-256 record ({exc.strerror})", digest
    if not recorded or recorded[0] != digest.encode():
        return "does not match its SHA-256 record (truncated, changed or replaced)", digest
    return None, digest


def _symbol_text(handle: ctypes.CDLL, name: str) -> str | None:
    """The NUL-terminated text of an exported char array, or None where there is none."""
    try:
        first = ctypes.c_char.in_dll(handle, name)
    except ValueError:
        return None
    return ctypes.string_at(ctypes.addressof(first)).decode(errors="replace")


def _open_checked(library: Path, key: str) -> ctypes.CDLL | str:
    """The library loaded (only ever after _inspect passed it) and its identity symbols
    checked: the handle, or what is wrong (the library is then closed again)."""
    try:
        handle = ctypes.CDLL(str(library))
    except OSError as exc:
        return f"cannot be loaded ({exc})"
    found = (_symbol_text(handle, "dlcc_library_key"), _symbol_text(handle, "dlcc_version"))
    if found == (key, _dlcc_version()):
        return handle
    _ctypes.dlclose(handle._handle)  # else a later dlopen of this path would find it loaded
    if None in found:
        return "lacks dlcc's identity symbols (not built by this dlcc)"
    return (f"was built for another library (key {found[0][:12]}..., dlcc {found[1]}; "
            f"expected {key[:12]}..., dlcc {_dlcc_version()})")


def _ready(library: Path, key: str, functions, flags: tuple[str, ...],
           folders: tuple[Path, ...]) -> tuple[ctypes.CDLL, float | None]:
    """The library, verified (see the module) and loaded: (its handle, seconds spent building
    it or None). A missing one is built; a damaged one (no record, another SHA-256, not
    loadable, another key or dlcc) rebuilt once. `functions()` gives the CasADi functions to
    build. Raises GeneratedCacheUnusable (untrusted, unusable, or still damaged after the
    rebuild) or CompilerUnavailable."""
    _prepare(folders)
    problem, digest = _inspect(library)
    if problem is None:
        opened = _open_checked(library, key)
        if not isinstance(opened, str):
            return opened, None
        problem = opened
    seconds = _compile(functions, flags, library, key, digest)
    again, _ = _inspect(library)
    if again is None:
        opened = _open_checked(library, key)
        if not isinstance(opened, str):
            return opened, seconds
        again = opened
    raise GeneratedCacheUnusable(
        f"the generated library {_shown(library)} {again}, even after rebuilding it (it "
        f"{problem} before); remove it, or use engine = \"compiled\"")


def _unlocked(lock: Path) -> bool:
    """Whether no process holds the build lock `lock` (a missing lock file: none does)."""
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)  # releases the probe's lock


def _remove_leftovers(folder: Path, stem: str) -> None:
    """Remove what interrupted builds (kill -9, power loss) left in the cache folder: their
    temporary folders (all of a build's temporary files are inside one). Called holding the
    lock of library `stem`, so no build of it is live: its leftovers go. Another library's go
    only where no process holds that library's lock (flock dies with its process, whatever
    its PID namespace, and a reused PID cannot fake it), and unnamed ones of older dlcc
    releases only once older than LEGACY_STALE_S."""
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        if not entry.name.startswith(TEMPORARY_PREFIX):
            continue
        match = _TEMPORARY_NAME.match(entry.name)
        try:
            if match is None:
                stale = time.time() - entry.stat(follow_symlinks=False).st_mtime > LEGACY_STALE_S
            else:
                stale = match.group(1) == stem or _unlocked(folder / f"{match.group(1)}.lock")
            if not stale:
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
        except OSError:
            continue


def _compile(functions, flags: tuple[str, ...], library: Path, key: str,
             seen: str | None) -> float | None:
    """Generate and compile the library of `functions()`, its identity symbols and its
    SHA-256 record, under the library's file lock; seconds spent, or None where another
    worker (re)built it while this one waited (its SHA-256 is no longer `seen` and it passes
    the record check)."""
    lock_path = library.with_suffix(".lock")
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    except OSError as exc:
        raise _unusable(library.parent, exc) from None
    with os.fdopen(fd, "r+b") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        problem, digest = _inspect(library)
        if problem is None and digest != seen:  # another worker built it while this one waited
            return None
        _remove_leftovers(library.parent, library.stem)
        compiler = find_compiler()
        try:
            return _build(functions, flags, library, key, compiler)
        except OSError as exc:  # the folder filled up, became read-only, ...
            raise _unusable(library.parent, exc) from None


def _build(functions, flags: tuple[str, ...], library: Path, key: str,
           compiler: list[str]) -> float:
    """The build itself (the caller holds the lock): in a temporary folder, renamed into
    place record first, then the library, each atomically."""
    import casadi

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"{TEMPORARY_PREFIX}{library.stem}-",
                                     dir=library.parent) as folder:
        source, identity = Path(folder) / "dlcc_dynamics.c", Path(folder) / "dlcc_identity.c"
        generator = casadi.CodeGenerator(source.name, {"with_header": False})
        names = []
        for function in functions():
            generator.add(function)
            names.append(function.name())
        generator.generate(folder + os.sep)
        identity.write_text(f"const char dlcc_library_key[] = {json.dumps(key)};\n"
                            f"const char dlcc_version[] = {json.dumps(_dlcc_version())};\n")
        sources = [str(source), str(identity)]
        if "tool_position" in names:
            batch = Path(folder) / "dlcc_batch.c"
            batch.write_text(BATCH_SOURCE)
            sources.append(str(batch))
        built = Path(folder) / library.name
        command = [*compiler, *flags, "-o", str(built), *sources, *LIBRARIES]
        try:
            result = subprocess.run(command, capture_output=True, text=True, check=False)
        except OSError as exc:
            raise CompilerUnavailable(f"dlcc could not run the C compiler "
                                      f"({shlex.join(command)}): {exc}") from exc
        if result.returncode != 0 or not built.exists():
            raise CompilerUnavailable(
                f"compiling dlcc's generated dynamics failed ({shlex.join(command)}, exit "
                f"{result.returncode}): {(result.stderr or result.stdout).strip()[-2000:]}")
        os.chmod(built, 0o700)
        os.chmod(source, 0o600)
        with open(built, "rb") as file:
            digest = hashlib.file_digest(file, "sha256").hexdigest()
        record = Path(folder) / "record"
        record.write_text(f"{digest}  {library.name}\n")
        os.chmod(record, 0o600)
        os.replace(source, library.with_suffix(".c"))
        # the record first: a reader between the two renames sees a mismatch, waits for the
        # lock and then finds the new library in place
        os.replace(record, record_path(library))
        os.replace(built, library)  # atomic: a library on disk is always complete
    return time.perf_counter() - start


def compile_dynamics(symbolic: SymbolicDynamics, native: bool | None = None,
                     cache: Path | str | None = None) -> GeneratedDynamics:
    """The generated library of `symbolic`, compiled at first use (see the module); native:
    built for this CPU, or portable (None: native_default())."""
    import casadi

    native = _native(native)
    flags = build_flags(native)
    key = library_key(symbolic, native)
    library = library_path(key, cache)
    with _LOADED_LOCK:
        loaded = _LOADED.get(library)
    if loaded is not None and loaded.key == key:
        return loaded
    handle, seconds = _ready(library, key,
                             lambda: tuple(getattr(symbolic, name) for name in FUNCTIONS), flags,
                             _private_folders(library.parent, cache))
    nq = symbolic.rnea.size1_in(0)
    sizes = (nq, symbolic.dof, symbolic.dof, symbolic.rnea.size1_in(3))
    generated = GeneratedDynamics(
        rnea=casadi.external("rnea", str(library)), aba=casadi.external("aba", str(library)),
        dof=symbolic.dof, library=library, key=key, native=native, symbolic=symbolic,
        build_seconds=seconds, cache=None if cache is None else Path(cache),
        _direct={name: _Direct(handle, name, sizes, symbolic.dof) for name in FUNCTIONS})
    with _LOADED_LOCK:
        return _LOADED.setdefault(library, generated)


def generated_dynamics(robot: RigidBodyModel, native: bool | None = None,
                       zero_below: float = ZERO_BELOW,
                       cache: Path | str | None = None) -> GeneratedDynamics:
    """The robot's RNEA and ABA with a payload p (see dlcc.dynamics.symbolic) as compiled C.

    native: built for this CPU (-march=native, fused multiply-add allowed), or portable
    (False; -ffp-contract=off): the two agree to round-off, not bit for bit; None: the
    default, native_default(). zero_below: as in `symbolic_dynamics`; by default 1e-12, which
    drops the round-off entries (6e-17) of a DH arm's placements: seed6r's ABA then takes 0.73 us
    instead of 1.21 us, and agrees with Pinocchio's to 2e-14 instead of 7e-15 (relative);
    0.0 keeps every double of the model. cache: the folder for the library, by default
    `cache_folder()`. Raises CompilerUnavailable when it must compile and cannot, and
    GeneratedCacheUnusable where the cache may not be loaded from (see the module).
    """
    from dlcc.dynamics.symbolic import symbolic_dynamics

    return compile_dynamics(symbolic_dynamics(robot, zero_below), native, cache)


def library_path(key: str, cache: Path | str | None = None) -> Path:
    """Where the library named by `key` lives: in `cache`, by default `cache_folder()`."""
    return Path(cache if cache is not None else cache_folder()) / f"dynamics-{key[:40]}.so"


def engine_library(robot: RigidBodyModel, native: bool | None = None,
                   zero_below: float = ZERO_BELOW, cache: Path | str | None = None,
                   geometry: str | None = None) -> Path:
    """The compiled library of the robot geometry's parametric dynamics (see
    dlcc.dynamics.symbolic.parametric_dynamics: rnea, aba, gravity, reference_torque of
    (state, theta) and the tool position), compiled at first use; what the compiled loop's
    generated engine loads. Every robot of the same geometry (any masses, inertias, armature,
    payload) shares it; finding it compiled costs neither CasADi nor a symbolic build.
    It is verified (see the module) and closed again before it is returned. Raises
    CompilerUnavailable when it must compile and cannot, and GeneratedCacheUnusable where the
    cache may not be loaded from. native: as in generated_dynamics. geometry: the robot's
    geometry_key(robot, zero_below), where the caller computed it just before (26 us each)."""
    native = _native(native)
    if geometry is None:
        geometry = geometry_key(robot, zero_below)
    key = _library_key(geometry, PARAMETRIC_FUNCTIONS, native)
    where = (key, None if cache is None else str(cache), os.environ.get("XDG_CACHE_HOME"),
             os.environ.get("HOME"))
    library = library_path(key, cache)
    folders = _private_folders(library.parent, cache)
    with _LOADED_LOCK:
        known = _ENGINE_LIBRARIES.get(where)
        failed = _ENGINE_FAILURES.get(where)
    if failed is not None:  # still damaged after a rebuild: not rebuilt on every run
        raise failed
    if known is not None and known[1] == _signature(library):
        _prepare(folders)  # a few stats: the folders' trust may have changed since
        return library

    def functions() -> tuple[casadi.Function, ...]:
        from dlcc.dynamics.symbolic import parametric_dynamics

        parametric = parametric_dynamics(robot, zero_below)
        return tuple(getattr(parametric, name) for name in PARAMETRIC_FUNCTIONS)

    flags = build_flags(native)
    try:
        handle, _ = _ready(library, key, functions, flags, folders)
    except GeneratedCacheUnusable as exc:
        if "even after rebuilding" in str(exc):
            with _LOADED_LOCK:
                _ENGINE_FAILURES[where] = exc
        raise
    signature = _signature(library)
    _ctypes.dlclose(handle._handle)  # checked: the kernel dlopens it again while it runs
    with _LOADED_LOCK:
        _ENGINE_LIBRARIES[where] = (library, signature)
    return library


def _signature(library: Path) -> tuple | None:
    """What tells a library file changed since it was verified (another inode, size, time,
    owner or mode), or None where it is gone."""
    try:
        info = os.lstat(library)
    except OSError:
        return None
    return (info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns, info.st_uid, info.st_mode)


def tool_positions(robot: RigidBodyModel, q: np.ndarray, native: bool | None = None,
                   zero_below: float = ZERO_BELOW, cache: Path | str | None = None) -> np.ndarray:
    """The tool frame's origin (m, world frame) at each row of q (N, nq) rad, by the robot
    geometry's engine library (its generated `tool_position`, row by row in C): Pinocchio's
    forward kinematics to round-off. The library is found (or built) and verified as
    `engine_library` does, loaded for the call and closed again; its errors are that
    function's."""
    q = np.ascontiguousarray(np.atleast_2d(np.asarray(q, dtype=float)))
    library = engine_library(robot, native, zero_below, cache)
    out = np.empty((len(q), 3))
    handle = ctypes.CDLL(str(library))  # verified above, as the kernel's dlopen of it is
    try:
        batch = handle.dlcc_tool_positions
        batch.restype = ctypes.c_int
        batch.argtypes = (ctypes.c_void_p, ctypes.c_longlong, ctypes.c_longlong,
                          ctypes.c_void_p)
        status = batch(q.ctypes.data, len(q), q.shape[1], out.ctypes.data)
    finally:
        _ctypes.dlclose(handle._handle)
    if status != 0:
        raise ValueError(f"the generated tool_position of {_shown(library)} refused "
                         f"{q.shape[1]} joint angles per row (status {status})")
    return out
