"""What a trial needs from a robot: build it, park it, and turn gripper poses into targets."""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from bench.sim.robot.gripper import GripperConfig


def index_of(ids: list[int]) -> slice | np.ndarray:
    """`ids` as a slice when they are consecutive (an arm's actuators are): writing a slice of
    data.ctrl costs a fraction of writing through an index array, and apply() runs every step."""
    arr = np.asarray(ids, dtype=np.int64)
    if len(arr) and bool((np.diff(arr) == 1).all()):
        return slice(int(arr[0]), int(arr[-1]) + 1)
    return arr


class Robot(Protocol):
    name: str
    actuators: slice | np.ndarray  # the arm's entries of data.ctrl (index_of), set by bind()

    def build(self, spec: mujoco.MjSpec, gripper: GripperConfig) -> None:
        """Add the robot (with the gripper) to the scene spec."""

    def bind(self, model: mujoco.MjModel) -> None:
        """Look up indices in the compiled model."""

    def home(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Park the robot out of the camera's view; returns the arm target vector."""

    def solve(self, model: mujoco.MjModel, position: np.ndarray, rotation: np.ndarray,
              seed: np.ndarray) -> np.ndarray | None:
        """Arm targets that put the TCP at the pose, or None when unreachable."""

    def apply(self, data: mujoco.MjData, target: np.ndarray) -> None:
        """Write the arm targets into data.ctrl."""

    def teleport(self, data: mujoco.MjData, target: np.ndarray) -> None:
        """Put the arm at the targets instantly (labelling skips free-space motion)."""
