"""Generated dynamics: CasADi's C code of the symbolic RNEA and ABA, compiled at first use.

`generated_dynamics(robot)` takes the robot's `symbolic_dynamics` (Pinocchio's RNEA and ABA on
casadi::SX, the payload p an input), has CasADi's code generator write them as straight-line
C, compiles that with the system C compiler (-O3 -ffp-contract=off: no fused multiply-add, as
in Pinocchio's baseline build) into a shared library in the user's cache folder, and loads
it. The library is named by a hash of everything that makes it: the model archive, tool frame
and `zero_below` (the symbolic build's key), the CasADi release, the flags, the platform (and
with `native=True` the CPU's feature flags); a later call, in this process or another, loads
it again without compiling. Concurrent workers are safe: one holds a file lock while it
compiles, into a temporary name renamed into place, and the others then load the finished
library.

Cache folder: $XDG_CACHE_HOME/dlcc/generated, or ~/.cache/dlcc/generated. Compiler: $CC if
set, else the first of cc, gcc, clang on PATH; none raises `dlcc.errors.CompilerUnavailable`
saying what to install, as does a failed compilation (with the compiler's message).

The library has CasADi's C interface for each of its two functions, `rnea` (inputs q, v, a,
p; output tau) and `aba` (inputs q, v, tau, p; output a), all dense float64 columns:

    int aba(const double** arg, double** res, long long* iw, double* w, int mem);
    int aba_work(long long* sz_arg, long long* sz_res, long long* sz_iw, long long* sz_w);

(the same for rnea; arg holds sz_arg pointers, the first four the inputs; res sz_res, the
first the output; w sz_w doubles of scratch; 0 is success). Reentrant: each thread its own w.
"""

from __future__ import annotations

import ctypes
import fcntl
import functools
import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dlcc.dynamics.parameters import PARAMETRIC_FUNCTIONS, geometry_key
from dlcc.dynamics.rigid_body import RigidBodyModel
from dlcc.errors import CompilerUnavailable

if TYPE_CHECKING:  # CasADi (0.4 s to import) only where code is generated or called through it
    import casadi

    from dlcc.dynamics.symbolic import ParametricDynamics, SymbolicDynamics

LAYOUT = 1  # of the generated library (functions, names, flags): part of its hash
FLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off")
NATIVE_FLAGS = ("-march=native",)
LIBRARIES = ("-lm",)  # sin, cos, sincos: loadable also where the process has no libm loaded
FUNCTIONS = ("rnea", "aba")
ZERO_BELOW = 1e-12  # generated_dynamics' default: placement entries below it are round-off

_LOADED: dict[Path, GeneratedDynamics] = {}
_LOADED_LOCK = threading.Lock()
# engine libraries known to exist in this process: (key, cache, XDG_CACHE_HOME, HOME) -> path
_ENGINE_LIBRARIES: dict[tuple, Path] = {}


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


def library_key(symbolic: SymbolicDynamics | ParametricDynamics, native: bool = False) -> str:
    """The hash naming the library of `symbolic` compiled with or without -march=native."""
    return _library_key(symbolic.key, getattr(symbolic, "FUNCTIONS", FUNCTIONS), native)


@functools.cache
def _casadi_version() -> str:
    """The installed CasADi release, read from its metadata (importing it takes 0.4 s)."""
    return metadata.version("casadi")


@functools.cache
def _library_key(build_key: str, functions: tuple[str, ...], native: bool) -> str:
    flags = FLAGS + (NATIVE_FLAGS if native else ())
    parts = [f"layout {LAYOUT}", build_key, "functions " + " ".join(functions),
             "libraries " + " ".join(LIBRARIES),
             f"casadi {_casadi_version()}",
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


def _compile(functions: tuple[casadi.Function, ...], flags: tuple[str, ...],
             library: Path) -> float | None:
    """Generate and compile the library of `functions` unless it exists; seconds spent, or
    None."""
    import casadi

    library.parent.mkdir(parents=True, exist_ok=True)
    with open(library.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if library.exists():  # another worker compiled it while this one waited
            return None
        compiler = find_compiler()
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix=".generate-", dir=library.parent) as folder:
            source = "dlcc_dynamics.c"
            generator = casadi.CodeGenerator(source, {"with_header": False})
            for function in functions:
                generator.add(function)
            generator.generate(folder + os.sep)
            built = Path(folder) / library.name
            command = [*compiler, *flags, "-o", str(built), str(Path(folder) / source),
                       *LIBRARIES]
            try:
                result = subprocess.run(command, capture_output=True, text=True, check=False)
            except OSError as exc:
                raise CompilerUnavailable(f"dlcc could not run the C compiler "
                                          f"({shlex.join(command)}): {exc}") from exc
            if result.returncode != 0 or not built.exists():
                raise CompilerUnavailable(
                    f"compiling dlcc's generated dynamics failed ({shlex.join(command)}, exit "
                    f"{result.returncode}): {(result.stderr or result.stdout).strip()[-2000:]}")
            os.replace(Path(folder) / source, library.with_suffix(".c"))
            os.replace(built, library)  # atomic: a library on disk is always complete
        return time.perf_counter() - start


def compile_dynamics(symbolic: SymbolicDynamics, native: bool = False,
                     cache: Path | str | None = None) -> GeneratedDynamics:
    """The generated library of `symbolic`, compiled at first use (see the module)."""
    import casadi

    flags = FLAGS + (NATIVE_FLAGS if native else ())
    key = library_key(symbolic, native)
    library = library_path(key, cache)
    with _LOADED_LOCK:
        loaded = _LOADED.get(library)
    if loaded is not None and loaded.key == key:
        return loaded
    seconds = _compile(tuple(getattr(symbolic, name) for name in FUNCTIONS), flags, library)
    handle = ctypes.CDLL(str(library))
    nq = symbolic.rnea.size1_in(0)
    sizes = (nq, symbolic.dof, symbolic.dof, symbolic.rnea.size1_in(3))
    generated = GeneratedDynamics(
        rnea=casadi.external("rnea", str(library)), aba=casadi.external("aba", str(library)),
        dof=symbolic.dof, library=library, key=key, native=native, symbolic=symbolic,
        build_seconds=seconds, cache=None if cache is None else Path(cache),
        _direct={name: _Direct(handle, name, sizes, symbolic.dof) for name in FUNCTIONS})
    with _LOADED_LOCK:
        return _LOADED.setdefault(library, generated)


def generated_dynamics(robot: RigidBodyModel, native: bool = False,
                       zero_below: float = ZERO_BELOW,
                       cache: Path | str | None = None) -> GeneratedDynamics:
    """The robot's RNEA and ABA with a payload p (see dlcc.dynamics.symbolic) as compiled C.

    native=True adds -march=native (results then agree with the default build to round-off,
    not bit for bit). zero_below: as in `symbolic_dynamics`; by default 1e-12, which drops the
    round-off entries (6e-17) of a DH arm's placements: seed6r's ABA then takes 0.73 us
    instead of 1.21 us, and agrees with Pinocchio's to 2e-14 instead of 7e-15 (relative);
    0.0 keeps every double of the model. cache: the folder for the library, by default
    `cache_folder()`. Raises CompilerUnavailable when it must compile and cannot.
    """
    from dlcc.dynamics.symbolic import symbolic_dynamics

    return compile_dynamics(symbolic_dynamics(robot, zero_below), native, cache)


def library_path(key: str, cache: Path | str | None = None) -> Path:
    """Where the library named by `key` lives: in `cache`, by default `cache_folder()`."""
    return Path(cache if cache is not None else cache_folder()) / f"dynamics-{key[:40]}.so"


def engine_library(robot: RigidBodyModel, native: bool = False, zero_below: float = ZERO_BELOW,
                   cache: Path | str | None = None) -> Path:
    """The compiled library of the robot geometry's parametric dynamics (see
    dlcc.dynamics.symbolic.parametric_dynamics: rnea, aba, gravity, reference_torque of
    (state, theta) and the tool position), compiled at first use; what the compiled loop's
    generated engine loads. Every robot of the same geometry (any masses, inertias, armature,
    payload) shares it; finding it compiled costs neither CasADi nor a symbolic build.
    Raises CompilerUnavailable when it must compile and cannot."""
    key = _library_key(geometry_key(robot, zero_below), PARAMETRIC_FUNCTIONS, native)
    where = (key, None if cache is None else str(cache), os.environ.get("XDG_CACHE_HOME"),
             os.environ.get("HOME"))
    with _LOADED_LOCK:
        known = _ENGINE_LIBRARIES.get(where)
    if known is not None:
        return known
    library = library_path(key, cache)
    if not library.exists():
        from dlcc.dynamics.symbolic import parametric_dynamics

        parametric = parametric_dynamics(robot, zero_below)
        flags = FLAGS + (NATIVE_FLAGS if native else ())
        _compile(tuple(getattr(parametric, name) for name in PARAMETRIC_FUNCTIONS), flags,
                 library)
    with _LOADED_LOCK:
        _ENGINE_LIBRARIES[where] = library
    return library
