"""Where graspbench caches work on disk, and the code digest that keys what code computes.

Everything under cache_root() is derived data: deleting it only costs time. Entries that
code computes (compiled models, settled scenes, loaded meshes) are keyed by code_digest(),
the hash of every bench/ source file, so a code change never reads a stale entry.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_CODE: str | None = None


def cache_root() -> Path:
    return Path(os.environ.get("GRASPBENCH_CACHE") or os.path.join(Path.home(), ".cache", "graspbench"))


def cache_enabled(what: str) -> bool:
    """GRASPBENCH_<WHAT>_CACHE=off turns one cache off."""
    return os.environ.get(f"GRASPBENCH_{what.upper()}_CACHE", "on").lower() not in ("off", "0", "false", "no")


def code_digest() -> str:
    """sha256 of every bench/ source file (once per process)."""
    global _CODE
    if _CODE is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
        _CODE = h.hexdigest()
    return _CODE


def write_atomic(path: Path, write) -> None:
    """write(tmp) then rename: readers never see half a file, and workers writing the same
    entry write the same bytes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp{path.suffix}")
    write(tmp)
    os.replace(tmp, path)
