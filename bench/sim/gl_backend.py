"""Choose MuJoCo's headless GL backend before anything imports mujoco."""

from __future__ import annotations

import ctypes.util
import os


def choose_gl_backend() -> str:
    """MUJOCO_GL if the user set it, else egl, else osmesa (mujoco reads it at import)."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if ctypes.util.find_library("EGL"):
        backend = "egl"
    elif ctypes.util.find_library("OSMesa"):
        backend = "osmesa"
    else:
        backend = "egl"  # fails later with a clear message from bench.sim.render
    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend
