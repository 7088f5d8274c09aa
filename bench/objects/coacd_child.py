"""CoACD in a process of its own: `python coacd_child.py WORKDIR PARENT_PID`.

Run as a plain script by bench.objects.decompose (subprocess, not multiprocessing: a bench
worker is a daemonic process, which multiprocessing forbids to have children, and a Ray
actor must not fork). It imports nothing of graspbench. WORKDIR holds `mesh.npz`
(vertices, faces) and `params.json` (CoACD's keyword arguments); it writes `hulls.npz`
(vertices of every hull, concatenated, and their counts). Any failure is a non-zero exit
with the reason as the last line of stderr.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import sys
from pathlib import Path


def _die_with_parent(parent_pid: int) -> None:
    """Linux: killed with the process that started it (a hung worker that is killed
    takes its CoACD with it)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:  # the parent died before the line above ran
        sys.exit(1)


def main(workdir: Path, parent_pid: int) -> None:
    _die_with_parent(parent_pid)
    import coacd
    import numpy as np

    coacd.set_log_level("error")
    with np.load(workdir / "mesh.npz") as z:
        vertices, faces = z["vertices"], z["faces"]
    params = json.loads((workdir / "params.json").read_text())
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **params)
    hulls = [np.asarray(v, dtype=np.float64) for v, _ in parts]
    if not hulls:
        sys.exit("CoACD returned no hulls")
    tmp = workdir / "hulls.tmp.npz"
    np.savez(tmp, vertices=np.concatenate(hulls), counts=np.array([len(h) for h in hulls], dtype=np.int64))
    os.replace(tmp, workdir / "hulls.npz")


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]))
