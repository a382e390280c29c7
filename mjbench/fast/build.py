"""Compile the C kernel (``kernel.c``) on first use and load it with ctypes.

The kernel is a plain shared library (no Python headers needed) built with the machine's C
compiler against the headers and the ``libmujoco.so`` that ship inside the ``mujoco`` wheel,
so its ``mj_*`` symbols and the ``mjcb_control`` hook are the very ones the Python bindings
use. The result is cached per (source, MuJoCo version, compiler, flags) in
``$MJBENCH_CACHE_DIR`` or ``$XDG_CACHE_HOME/mjbench`` (default ``~/.cache/mjbench``); a
later process loads it in milliseconds.

Environment:

* ``CC``: the compiler (default ``cc``, then ``gcc``, ``clang``);
* ``MJBENCH_CACHE_DIR``: where the built library is cached;
* ``MJBENCH_FAST_REBUILD=1``: ignore the cache.

Without a compiler, :func:`load_kernel` raises :class:`FastPathUnavailable` (an
``ImportError``) saying so; ``controller.implementation: reference`` keeps working.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import mujoco

SOURCE = Path(__file__).with_name("kernel.c")


def source_abi(text: str) -> int:
    """``MJB_ABI`` as kernel.c defines it (the number's one home)."""
    match = re.search(r"^#define MJB_ABI (\d+)\b", text, re.MULTILINE)
    if match is None:
        raise FastPathUnavailable(f"{SOURCE} defines no MJB_ABI; reinstall mjbench")
    return int(match.group(1))


BASE_FLAGS = ("-O2", "-fPIC", "-shared", "-std=c11", "-ffp-contract=off", "-fno-fast-math", "-fvisibility=default")

_lock = threading.Lock()
_library: ctypes.CDLL | None = None


class FastPathUnavailable(ImportError):
    """The compiled kernel cannot be built or loaded here (no compiler, no libmujoco, ...)."""


try:
    ABI = source_abi(SOURCE.read_text())  # the parameter structs' version, checked against the built library
except OSError:
    ABI = -1  # no source: build_kernel says so


def mujoco_paths() -> tuple[Path, Path]:
    """(include folder, libmujoco shared library) of the installed ``mujoco`` wheel."""
    root = Path(mujoco.__file__).resolve().parent
    include = root / "include"
    libs = sorted(root.glob("libmujoco.so*")) + sorted(root.glob("libmujoco*.dylib"))
    if not (include / "mujoco" / "mujoco.h").is_file() or not libs:
        raise FastPathUnavailable(
            f"the mujoco wheel at {root} has no include/mujoco/mujoco.h or libmujoco shared library; "
            "the fast controller needs both (use controller.implementation: reference)"
        )
    exact = [p for p in libs if p.name.endswith(mujoco.__version__)]
    return include, (exact or libs)[0]


def find_compiler() -> str:
    """The C compiler to use: ``$CC``, else the first of cc, gcc, clang on PATH."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in candidates:
        path = shutil.which(name.split()[0])
        if path:
            return path
    raise FastPathUnavailable(
        "no C compiler found (tried " + ", ".join(candidates) + "): install gcc (e.g. apt-get install gcc) "
        "or set CC to build the fast controller; controller.implementation: reference needs none"
    )


def _cpu_flags() -> tuple[str, ...]:
    """``-mfma`` where the CPU has FMA: fma() is then one instruction (same result either way)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return ()
    for line in text.splitlines():
        if line.startswith("flags"):
            return ("-mfma",) if " fma" in line else ()
    return ()


def cache_dir() -> Path:
    override = os.environ.get("MJBENCH_CACHE_DIR")
    if override:
        return Path(override)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "mjbench"


def _compiler_version(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def build_kernel(*, force: bool = False) -> Path:
    """Compile ``kernel.c`` into the cache (unless an identical build is there); return its path."""
    include, libmujoco = mujoco_paths()
    cc = find_compiler()
    flags = BASE_FLAGS + _cpu_flags()
    try:
        source = SOURCE.read_bytes()
    except OSError as error:
        raise FastPathUnavailable(
            f"the kernel source {SOURCE} is missing ({error}); reinstall mjbench with its package data"
        ) from None
    key = hashlib.sha256(
        b"\0".join(
            [source, mujoco.__version__.encode(), str(libmujoco).encode(), cc.encode(),
             _compiler_version(cc).encode(), " ".join(flags).encode(), sys.platform.encode()]
        )
    ).hexdigest()[:16]
    target = cache_dir() / f"mjbench_kernel_{key}.so"
    if target.is_file() and not force:
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        out = Path(tmp) / target.name
        command = [cc, *flags, f"-I{include}", str(SOURCE), "-o", str(out), str(libmujoco),
                   f"-Wl,-rpath,{libmujoco.parent}", "-lm"]
        try:
            result = subprocess.run(command, capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.SubprocessError) as error:
            raise FastPathUnavailable(f"could not run the C compiler {cc}: {error}") from None
        if result.returncode != 0:
            raise FastPathUnavailable(
                f"compiling the fast controller failed ({' '.join(command)}):\n{result.stderr.strip()}"
            )
        os.replace(out, target)  # atomic: a concurrent build of the same key writes the same bytes
    return target


def load_kernel() -> ctypes.CDLL:
    """The kernel library (built on first use, then cached), with its functions' signatures set."""
    global _library
    with _lock:
        if _library is not None:
            return _library
        path = build_kernel(force=os.environ.get("MJBENCH_FAST_REBUILD") == "1")
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as error:
            raise FastPathUnavailable(f"could not load the fast controller {path}: {error}") from None
        _declare(lib)
        if lib.mjb_abi() != ABI:
            raise FastPathUnavailable(f"{path} has ABI {lib.mjb_abi()}, expected {ABI}; rebuild it")
        _library = lib
        return lib


def _declare(lib: ctypes.CDLL) -> None:
    vp, i, ll = ctypes.c_void_p, ctypes.c_int, ctypes.c_longlong
    signatures = {
        "mjb_abi": ([], i),
        "mjb_magic": ([], ctypes.c_double),
        "mjb_maxq": ([], i),
        "mjb_nslots": ([], i),
        "mjb_struct_size": ([i], ll),
        "mjb_fault_kind_known": ([i], i),
        "mjb_check_faults": ([vp, i], i),
        "mjb_slot_set": ([i, vp, vp], None),
        "mjb_slot_set_hook": ([i, vp, ll, vp], None),
        "mjb_slot_set_error": ([i, ctypes.c_char_p], None),
        "mjb_slot_clear": ([i], None),
        "mjb_slot_call": ([i, vp, vp], i),
        "mjb_set_batch": ([vp, i], None),
        "mjb_monitor_scan": ([vp, vp, vp, i, ctypes.c_double, vp, i, ctypes.c_double, vp], i),
        "mjb_step_watched": ([vp, vp, i, i, vp, i, ctypes.c_double, vp, i, ctypes.c_double, ll, vp, i, vp,
                              ctypes.c_double, vp, ctypes.c_double, vp, ctypes.c_char_p, i], i),
        "mjb_forward_rows": ([vp, vp, vp, i, i, i, vp, vp, i, vp, vp, vp, vp, vp, vp, i, vp, vp, vp], i),
        "mjb_lockstep_sense": ([i, vp, vp, ll, vp, vp, vp, vp, vp, vp], ll),
        "mjb_lockstep_finish": ([i, vp, vp, ll, vp, vp, vp, vp, vp, vp, i], None),
    }
    for name, (args, restype) in signatures.items():
        function = getattr(lib, name)
        function.argtypes = args
        function.restype = restype


def function_address(lib: ctypes.CDLL, name: str) -> int:
    """Address of an exported C function (e.g. ``mjb_control_batch``)."""
    return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
