"""Where graspbench caches work on disk, how an entry is stored and checked, and the code
digest that keys what code computes.

Everything under cache_root() is derived data: deleting it only costs time. Entries that
code computes (compiled models, settled scenes, loaded meshes) are keyed by code_digest(),
the hash of every bench/ source file, so a code change never reads a stale entry.

Every entry is one file in one envelope (write_entry/read_entry): a magic line, the entry's
own key and the sha256 of its payload. A read checks all three, so a truncated, garbled or
foreign file (another entry's, another program's) is never used: read_entry warns, deletes
it and returns None, and the caller rebuilds the entry. A cache that cannot be written (a
read-only folder, a full disk) never fails a run either: the entry is computed and used,
and one warning says it was not stored. `check_cache_root()` runs first in every command
that simulates and turns an unusable GRASPBENCH_CACHE into one line.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

from bench.errors import BenchError

T = TypeVar("T")
_CODE: str | None = None
MAGIC = b"graspbench-cache/1\n"
_WARNED_UNWRITABLE = False


def cache_root() -> Path:
    return Path(os.environ.get("GRASPBENCH_CACHE") or os.path.join(Path.home(), ".cache", "graspbench"))


def cache_enabled(what: str) -> bool:
    """GRASPBENCH_<WHAT>_CACHE=off turns one cache off."""
    return os.environ.get(f"GRASPBENCH_{what.upper()}_CACHE", "on").lower() not in ("off", "0", "false", "no")


def check_cache_root() -> Path:
    """The cache folder, created if missing; BenchError (one line) when it cannot be used."""
    root = cache_root()
    where = f"the cache folder {root} (GRASPBENCH_CACHE)"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BenchError(f"{where} cannot be created ({exc.strerror or exc}); "
                         "set GRASPBENCH_CACHE to a writable folder") from None
    if not root.is_dir():
        raise BenchError(f"{where} is not a folder; set GRASPBENCH_CACHE to a writable folder")
    if not os.access(root, os.W_OK | os.X_OK):
        raise BenchError(f"{where} is not writable; set GRASPBENCH_CACHE to a writable folder")
    return root


def code_digest() -> str:
    """sha256 of every bench/ source file, Python and C (once per process)."""
    global _CODE
    if _CODE is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for path in sorted([*root.rglob("*.py"), *root.rglob("*.c")]):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
        _CODE = h.hexdigest()
    return _CODE


def write_atomic(path: Path, write) -> None:
    """write(tmp) then rename: readers never see half a file, and workers writing the same
    entry write the same bytes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def warn(message: str) -> None:
    """One line on stderr, above any progress bar (workers' stderr is the terminal's)."""
    from tqdm import tqdm

    tqdm.write(f"warning: {message}", file=sys.stderr)


def write_entry(path: Path, key: str, payload: bytes) -> None:
    """Store one cache entry (atomically); a cache that cannot be written warns once and
    the run goes on without storing."""
    global _WARNED_UNWRITABLE
    header = MAGIC + key.encode() + b"\n" + hashlib.sha256(payload).hexdigest().encode() + b"\n"
    try:
        write_atomic(path, lambda tmp: tmp.write_bytes(header + payload))
    except OSError as exc:
        if not _WARNED_UNWRITABLE:
            _WARNED_UNWRITABLE = True
            warn(f"cannot store cache entries in {cache_root()} ({exc.strerror or exc}); computing without storing")


def read_entry(path: Path, key: str) -> bytes | None:
    """The payload of the entry at `path` if it is whole and is `key`'s; None when there
    is none. A damaged or foreign file is reported, deleted and treated as missing."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        return _damaged(path, f"unreadable: {exc.strerror or exc}")
    if not data.startswith(MAGIC):
        return _damaged(path, "not a graspbench cache entry")
    # The header's two lines located by index: partition() would copy the payload (models are
    # 3-20 MB) once per line; the payload is sliced out once, after its digest matched.
    key_end = data.find(b"\n", len(MAGIC))
    digest_end = data.find(b"\n", key_end + 1) if key_end >= 0 else -1
    if digest_end < 0 or data[len(MAGIC):key_end] != key.encode():
        return _damaged(path, "another entry's file")
    if hashlib.sha256(memoryview(data)[digest_end + 1:]).hexdigest().encode() != data[key_end + 1:digest_end]:
        return _damaged(path, "truncated or corrupt")
    return data[digest_end + 1:]


def load_entry(path: Path, key: str, decode: Callable[[bytes], T], what: str) -> T | None:
    """decode(payload) of the entry at `path` (read_entry's checks first); None when there is
    none, or when its payload cannot be decoded as `what` (written by a bug, or by another
    version of a library): that entry is reported and deleted like a damaged one."""
    data = read_entry(path, key)
    if data is None:
        return None
    try:
        return decode(data)
    except Exception as exc:
        _damaged(path, f"not {what} ({type(exc).__name__})")
        return None


def _damaged(path: Path, why: str) -> None:
    warn(f"cache entry {path} is {why}; rebuilding it")
    with contextlib.suppress(OSError):
        path.unlink()
    return None


@contextlib.contextmanager
def entry_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on `path`'s entry (a `.lock` file beside it, flock: released
    when the holder exits or dies), so that processes needing the same entry compute it
    once: the others wait, then read what the first stored. Without a writable cache
    folder there is nothing to share, and no lock is taken."""
    lock = path.with_name(path.name + ".lock")
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock
