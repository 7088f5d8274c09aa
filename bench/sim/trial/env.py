"""TrialEnv: one trial of one grasp, scored like Jacquard's SGT (the protocol: bench.sim.trial).
execute() picks the first reachable grasp, applies the nudge, runs the phases
(bench.sim.trial.phases) and returns the TrialResult."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from bench.camera import metres_to_px, table_depth
from bench.grasp import Grasp, Rectangle, as_rectangle
from bench.policy import Observation, Plan
from bench.sim.trial.closed_loop import observe_wrist, wrist_camera_pose
from bench.sim.trial.config import Goal, TrialFailure, TrialResult, choose_drop_point
from bench.sim.trial.nudge import apply_nudge
from bench.sim.trial.phases import run_phases
from bench.sim.trial.state import TrialState


class TrialEnv(TrialState):
    """A TrialState that runs trials; the compiled model is reused across poses."""

    def execute(self, grasps: list[Grasp], obs: Observation, on_phase: Callable[[str], None] | None = None,
                replan: Callable[[Observation], Plan] | None = None,
                offset: tuple[np.ndarray, float] | None = None) -> TrialResult:
        """Run the first reachable grasp; `on_phase(name)` is called after each phase;
        `replan(wrist_observation)` asks the policy again (bench.policy.call_policy) when
        TrialConfig.replan_hz > 0; `offset` (metres, yaw radians about the approach): where
        the arm really goes is that far from the chosen grasp (bench.sim.trial.graded)."""
        timings: dict[str, float] = {}
        if not grasps:
            return TrialResult(False, "no_grasp", timings=timings)
        cfg = self.cfg
        jaw_px = metres_to_px(cfg.gripper.jaw, obs.K, table_depth(obs.depth))
        t0 = time.perf_counter()
        chosen = self.reachable(grasps, obs, self.target)
        timings["ik"] = round(time.perf_counter() - t0, 5)
        if chosen is None:
            return TrialResult(False, "unreachable", timings=timings, detail="no grasp had IK solutions")
        index, grasp, goal = chosen
        if offset is not None:
            goal = self.offset_goal(goal, *offset)
            if goal is None:
                return TrialResult(False, "unreachable", executed_index=index, timings=timings,
                                   detail="the perturbed grasp pose had no IK solution")
        wg = goal.wg
        rect = as_rectangle(grasp, jaw_px)
        result = TrialResult(False, None, executed_index=index, world_grasp=wg.to_dict(),
                             image_grasp={"x": rect.x, "y": rect.y, "theta_deg": rect.theta_deg,
                                          "opening": rect.opening, "jaw": rect.jaw, "score": rect.score,
                                          # what the policy returned, so a report draws it as such
                                          "kind": "rectangle" if isinstance(grasp, Rectangle) else "double_dot"},
                             timings=timings)
        self._rise = 0.0
        self._lost: dict | None = None
        self._on_phase = on_phase
        self._replan = replan if cfg.replan_hz > 0 else None
        self._replans = 0
        result.nudge = apply_nudge(self)
        pos0 = self.object_pos()
        drop = choose_drop_point(pos0[:2], cfg.drop_points)
        result.carry_m = round(float(np.hypot(drop[0] - pos0[0], drop[1] - pos0[1])), 4)
        self._goal = goal
        try:
            run_phases(self, drop)
            result.success = True
        except TrialFailure as f:
            result.reason, result.detail = f.reason, f.detail
        finally:
            timings.update(self._timings)
        result.world_grasp = self._goal.wg.to_dict()  # the closed loop may have moved it
        result.replans = self._replans
        result.opening_clipped = bool(self._goal.wg.opening > cfg.gripper.max_opening)
        result.object_rise_m = round(self._rise, 4)
        result.max_penetration_m = round(self._max_pen, 5)
        result.peak_contact_n = round(float(self._peak_contact), 1)
        result.lost_at = self._lost
        return result

    def offset_goal(self, goal: Goal, shift: np.ndarray, yaw: float) -> Goal | None:
        """`goal` moved by `shift` and turned by `yaw` about its approach axis, with IK
        solutions for its pre-grasp and grasp poses (None when it has none)."""
        wg = goal.wg
        k = wg.approach / np.linalg.norm(wg.approach)
        axis = wg.axis * np.cos(yaw) + np.cross(k, wg.axis) * np.sin(yaw) + k * np.dot(k, wg.axis) * (1 - np.cos(yaw))
        return self.goal_for(replace(wg, position=wg.position + shift, axis=axis), self.target)

    def wrist_camera_pose(self) -> np.ndarray:
        return wrist_camera_pose(self)

    def observe_wrist(self) -> Observation:
        return observe_wrist(self)
