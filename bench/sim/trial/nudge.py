"""The seeded push or turn after the first observation (TrialConfig.nudge), so that an
open-loop plan goes stale."""

from __future__ import annotations

import mujoco
import numpy as np

from bench.sim.trial.config import NUDGES
from bench.sim.trial.state import TrialState


def apply_nudge(env: TrialState) -> dict | None:
    """The seeded push or turn of TrialConfig.nudge, applied to the scene and to its
    robot-free copy alike (so a collision is still judged on what the robot did)."""
    kind = env.cfg.nudge
    if kind == "none":
        return None
    if kind not in NUDGES:
        raise ValueError(f"unknown nudge {kind!r} ({', '.join(NUDGES)})")
    rng = np.random.default_rng([env.scene.seed if env.scene else 0, 0x6E75])
    shift, angle = np.zeros(3), 0.0
    if kind == "push":
        a = rng.uniform(0, 2 * np.pi)
        shift[:2] = env.cfg.nudge_push * np.array([np.cos(a), np.sin(a)])
    else:
        angle = float(np.radians(rng.uniform(-env.cfg.nudge_turn_deg, env.cfg.nudge_turn_deg)))
    move_object(env, shift, angle)
    return {"kind": kind, "shift_m": [round(float(v), 4) for v in shift[:2]],
            "turn_deg": round(float(np.degrees(angle)), 2)}


def move_object(env: TrialState, shift: np.ndarray, angle: float) -> None:
    """Turn the object by `angle` (radians) about the vertical through its centre of mass and
    shift it by `shift` (metres), in the scene and in its robot-free copy alike."""
    qz = np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])
    Rz = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    env._alone_copy()  # loaded and holding the scene, to be moved with it
    env._alone_fresh = False  # the copy no longer holds the settled scene (bench.sim.alone_cache)
    for model, data, body, adr in ((env.model, env.data, env.obj_body, env.obj_adr),
                                   (env._alone_model, env._alone, env._alone_body, env._alone_adr)):
        com = data.xipos[body].copy()
        pos = data.qpos[adr:adr + 3].copy()
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, qz, data.qpos[adr + 3:adr + 7].copy())
        data.qpos[adr:adr + 3] = com + Rz @ (pos - com) + shift
        data.qpos[adr + 3:adr + 7] = quat
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
