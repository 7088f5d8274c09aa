"""Grasp lines computed from a scene's true object pose, for the physics sanity tests."""

from __future__ import annotations

import mujoco
import numpy as np

from bench.camera import world_to_pixel
from bench.sim.scene import SceneConfig


def body_axes(scene) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, scene.object_quat)
    return R.reshape(3, 3)


def horizontal_axes(scene, extents) -> list[tuple[float, np.ndarray]]:
    """(extent, world axis) of the object's two most horizontal body axes, shortest first."""
    R = body_axes(scene)
    idx = np.argsort(np.abs(R[2, :]))[:2]
    return sorted(((float(extents[i]), R[:, i]) for i in idx), key=lambda t: t[0])


def line_across(scene, axis: np.ndarray, opening_m: float, offset: np.ndarray | None = None,
                cfg: SceneConfig | None = None) -> str:
    """A Jacquard line whose opening axis is the world `axis`, centred on the object (+ offset)."""
    cam = (cfg or SceneConfig()).camera
    centre = scene.object_pos + (offset if offset is not None else 0.0)
    u, v, z = world_to_pixel(centre, cam.K, cam.pose)
    u2, v2, _ = world_to_pixel(centre + 0.01 * axis, cam.K, cam.pose)
    theta = np.degrees(np.arctan2(v2 - v, u2 - u))
    opening_px = opening_m * cam.K[0, 0] / z
    return f"{u:.2f};{v:.2f};{theta:.2f};{opening_px:.2f};{0.02 * cam.K[0, 0] / z:.2f}"
