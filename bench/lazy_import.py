"""A module imported on first use (the standard library's importlib.util.LazyLoader).

trimesh (with scipy.spatial and networkx) takes about 0.7 s to import here, and a worker that
meets only objects it has prepared before (bench.objects.prepared) never calls it: the modules
that need it on a cold path bind it with `trimesh = lazy_import("trimesh")`, and the import
happens at the first attribute read.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_import(name: str) -> ModuleType:
    """`name`, loaded when one of its attributes is first read (already loaded: itself)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
