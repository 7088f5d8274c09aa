"""The trial loop's per-step work in compiled code (steploop.c), built on first use.

`TrialState._run` hands its steps here; the C loop does what the Python loop
(`TrialState._run_python`, the reference) does at every step, with the same floating-point
operations, and stops at a step whose checks might end the trial, leaving those checks to
the reference Python code on the same state. Trials are therefore the same records either way
(tests/test_compiled_loop.py compares both loops trial by trial).

The library is compiled with the machine's C compiler (`cc`, or $CC) against the headers and
library in the mujoco wheel, into the cache (`native/`, keyed by the source, the MuJoCo
version and the flags; checked when read like every entry), once per cache (about 0.3 s). Without a compiler, or with
GRASPBENCH_COMPILED_LOOP=off, trials run the Python loop: the same records, more slowly.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from bench.cache import cache_root, entry_lock, read_entry, warn, write_entry

SOURCE = Path(__file__).with_name("steploop.c")
# -ffp-contract=off: no fused multiply-add, so each operation rounds as Python's does (aarch64
# compilers contract by default). No -ffast-math, for the same reason.
FLAGS = ["-O2", "-ffp-contract=off", "-fPIC", "-shared", "-std=c11"]
WATCH_NONE, WATCH_GUARD, WATCH_HOLDING = 0, 1, 2

c_double_p = ctypes.POINTER(ctypes.c_double)
c_int_p = ctypes.POINTER(ctypes.c_int)
c_uchar_p = ctypes.POINTER(ctypes.c_ubyte)


class StepLoop(ctypes.Structure):
    """steploop.c's StepLoop, field for field."""

    _fields_ = [
        ("start", ctypes.c_int), ("nsteps", ctypes.c_int), ("n_arm", ctypes.c_int),
        ("goals", c_double_p), ("arm", c_int_p), ("dt", ctypes.c_double),
        ("closing", ctypes.c_int), ("opening", ctypes.c_int),
        ("close_t0", ctypes.c_double), ("close_half0", ctypes.c_double),
        ("open_t0", ctypes.c_double), ("open_half0", ctypes.c_double),
        ("close_speed", ctypes.c_double), ("half_max", ctypes.c_double),
        ("backlash", ctypes.c_double), ("slack", ctypes.c_double),
        ("n_fingers", ctypes.c_int), ("finger_jnt", c_int_p), ("finger_qadr", c_int_p),
        ("pad_l", ctypes.c_int), ("pad_r", ctypes.c_int), ("peak", ctypes.c_double),
        ("found_adr", ctypes.c_int), ("dist_adr", ctypes.c_int),
        ("max_pen", ctypes.c_double), ("max_penetration", ctypes.c_double),
        ("is_obj", c_uchar_p), ("is_robot", c_uchar_p), ("bits_of", c_int_p),
        ("watch", ctypes.c_int), ("interference", ctypes.c_double), ("force_limit", ctypes.c_double),
        ("grace", ctypes.c_int), ("missing_l", ctypes.c_int), ("missing_r", ctypes.c_int),
        ("clear", ctypes.c_int), ("obj_body", ctypes.c_int),
        ("z0", ctypes.c_double), ("clear_height", ctypes.c_double),
        ("touch_target", c_uchar_p),
        ("sim_time", ctypes.c_double), ("done", ctypes.c_int), ("pending", ctypes.c_int),
        ("error", ctypes.c_char * 512),
    ]


def enabled() -> bool:
    return os.environ.get("GRASPBENCH_COMPILED_LOOP", "on").lower() not in ("off", "0", "false", "no")


def _mujoco_library() -> Path:
    """The libmujoco that the mujoco package itself loaded (one copy of MuJoCo in the process)."""
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) or sorted(folder.glob("libmujoco*.dylib"))
    if not found:
        raise OSError(f"no libmujoco in {folder}")
    return found[0]


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


def library_key() -> str:
    """What the built library depends on: its source, MuJoCo's version, the flags, the platform."""
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(" ".join([mujoco.__version__, *FLAGS, platform.machine(), sys.platform]).encode())
    return h.hexdigest()[:20]


def build() -> bytes:
    """steploop.c compiled into a shared library; OSError naming the compiler's complaint."""
    cc = _compiler()
    if cc is None:
        raise OSError("no C compiler (cc, gcc or $CC) found")
    lib = _mujoco_library()
    include = Path(mujoco.__file__).parent / "include"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "steploop.so"
        cmd = [cc, *FLAGS, "-I", str(include), str(SOURCE), "-o", str(out), str(lib), f"-Wl,-rpath,{lib.parent}"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise OSError(f"{cc} failed: {(done.stderr or done.stdout).strip()[:400]}")
        return out.read_bytes()


_LOADED: ctypes.CDLL | None | bool = False  # False: not tried yet; None: unavailable


def _load(binary: bytes) -> ctypes.CDLL:
    """The library from its bytes (a checked cache entry): written to a temporary file for the
    loader, which keeps it mapped after the file is gone."""
    with tempfile.NamedTemporaryFile(suffix=".so") as tmp:
        tmp.write(binary)
        tmp.flush()
        # PyDLL: the call keeps the GIL, so a MuJoCo warning handler that calls into Python is safe.
        lib = ctypes.PyDLL(tmp.name)
    lib.gb_run_steps.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(StepLoop)]
    lib.gb_run_steps.restype = ctypes.c_int
    lib.gb_replay.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, c_double_p, c_int_p, c_double_p, c_int_p]
    lib.gb_replay.restype = None
    return lib


def library() -> ctypes.CDLL | None:
    """The loaded library, built into the cache (an entry like any other: checked when read,
    rebuilt when damaged) if it is not there; None, with one warning, when it cannot be built;
    None when GRASPBENCH_COMPILED_LOOP=off."""
    global _LOADED
    if _LOADED is not False:
        return _LOADED or None
    _LOADED = None
    if not enabled():
        return None
    key = library_key()
    path = cache_root() / "native" / f"steploop-{key}.so"
    try:
        with entry_lock(path):
            binary = read_entry(path, key)
            if binary is None:
                binary = build()
                write_entry(path, key, binary)
        _LOADED = _load(binary)
    except OSError as exc:
        warn(f"the compiled trial loop is unavailable ({exc}); trials run the Python loop "
             "(the same records, more slowly)")
        _LOADED = None
    return _LOADED or None


def int_array(values) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(values, dtype=np.intc))


def pointer(array: np.ndarray, kind):
    """`array`'s buffer as a ctypes pointer (the caller keeps `array` alive)."""
    return array.ctypes.data_as(kind)
