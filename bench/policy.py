"""The policy interface, the registry of built-in policies and loading user policies.

A policy is any object with `plan(obs) -> list[Grasp]` (best first) and, optionally,
`reset(seed)`, called before every trial so that a stochastic policy is a function of the
trial's seed. `obs` is a PolicyInput; its mask is None unless the run allows masks.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bench.errors import BenchError
from bench.grasp import Grasp


@dataclass(frozen=True)
class PolicyInput:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres
    mask: np.ndarray | None  # (H, W) bool, only when the run allows masks
    K: np.ndarray  # 3x3
    cam_pose: np.ndarray  # 4x4 world-from-camera, OpenCV axes


class Policy(Protocol):
    def plan(self, obs: PolicyInput) -> list[Grasp]: ...


def _baseline(name: str) -> Callable[[], Any]:
    def make() -> Any:
        from policies import baselines

        return getattr(baselines, name)()

    return make


POLICIES: dict[str, Callable[[], Any]] = {
    "random": _baseline("RandomAntipodal"),
    "centroid": _baseline("MaskCentroid"),
}


def load_policy(name: str) -> Any:
    """A registered name, or `package.module:ClassName` for a user's policy."""
    if name in POLICIES:
        return POLICIES[name]()
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise BenchError(f"cannot import policy module '{module_name}': {exc}") from None
        factory = getattr(module, attr, None)
        if factory is None:
            raise BenchError(f"module '{module_name}' has no '{attr}'")
        policy = factory()
        if not callable(getattr(policy, "plan", None)):
            raise BenchError(f"'{name}' has no plan(obs) method")
        return policy
    raise BenchError(f"unknown policy '{name}' (known: {', '.join(POLICIES)}, or module:Class)")
