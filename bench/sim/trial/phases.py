"""The phases of a trial, in order: pre-grasp, guarded approach, close, lift, move, release
(the protocol in bench.sim.trial). Each raises TrialFailure with the reason when the trial
fails there."""

from __future__ import annotations

import mujoco
import numpy as np

from bench.sim.trial.closed_loop import replan_step
from bench.sim.trial.config import TrialFailure
from bench.sim.trial.holding import ApproachGuard, HoldingWatch
from bench.sim.trial.state import TrialState


def run_phases(env: TrialState, drop: np.ndarray) -> None:
    """Run the goal env._goal through every phase (the move and the release only without
    stop_after_lift), recording each phase's seconds in env._timings; raises TrialFailure."""
    cfg, g = env.cfg, env.cfg.gripper
    env._timings: dict[str, float] = {}
    pos0 = env.object_pos()
    open_to = min(g.max_opening, env._goal.wg.opening + g.opening_margin) / 2
    period = 1.0 / cfg.replan_hz if cfg.replan_hz > 0 else 0.0

    def pregrasp() -> None:
        env.drive.lock(env.data, open_to)
        q_pre = env._goal.q_pre
        if cfg.start_at_pregrasp:
            env.robot.teleport(env.data, q_pre)
            env.target = q_pre.copy()
            env.data.qpos[list(env.grip.finger_qpos)] = open_to
            mujoco.mj_forward(env.model, env.data)
            env._run([q_pre], 0.05)
        elif env._replan is None:
            env._run([q_pre], cfg.t_pregrasp)
        else:  # the same move in slices of one re-planning period, heading for the latest goal
            left = cfg.t_pregrasp
            while left > 1e-9:
                dt = min(period, left)
                env._run([env.target + (env._goal.q_pre - env.target) * (dt / left)], dt)
                left -= dt
                if left > 1e-9:
                    replan_step(env, tracking=False)

    guard = ApproachGuard(env)

    def approach() -> None:
        if env._replan is None:
            env._run(env._plan_line(env._goal.pre, env._goal.wg.position, env._goal.R), cfg.t_approach,
                      watch=guard)
        else:  # slices at the open-loop speed, re-planning until replan_until short of the grasp
            speed = cfg.pregrasp_distance / cfg.t_approach
            # A target that keeps moving, or fingers held up short of it below the force limit, would
            # chase forever: after 4x the open loop's approach time the loop stops re-planning (a
            # gripper then still short of its goal stalls below: collision).
            deadline = env.sim_time + 4 * cfg.t_approach
            while env.sim_time < deadline:
                p = env.tcp()[0]
                gap = float(np.linalg.norm(env._goal.wg.position - p))
                if gap <= cfg.replan_until + 1e-6:
                    break
                step = min(gap - cfg.replan_until, speed * period)
                end = p + (env._goal.wg.position - p) * (step / gap)
                env._run(env._plan_line(p, end, env._goal.R), step / speed, watch=guard)
                replan_step(env, tracking=True)
            p = env.tcp()[0]
            gap = float(np.linalg.norm(env._goal.wg.position - p))
            env._run(env._plan_line(p, env._goal.wg.position, env._goal.R), max(gap / speed, 0.05), watch=guard)
        wg = env._goal.wg
        alone_pos, alone_quat = env._alone_pose()
        shift = np.linalg.norm(env.object_pos() - alone_pos)
        turn = np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(env.object_quat(), alone_quat))))))
        if shift > cfg.collision_shift or turn > cfg.collision_turn_deg:
            raise TrialFailure("collision", f"the robot pushed the object {shift * 100:.1f} cm / {turn:.0f} deg before closing")
        reached = np.linalg.norm(env.tcp()[0] - wg.position)
        if reached > cfg.stall_error:
            raise TrialFailure("collision", f"gripper stalled {reached * 1000:.0f} mm short of the grasp pose")

    def close() -> None:
        env.begin_squeeze()
        env.drive.close(env.data)
        env._run([env.target], cfg.t_close)
        left, right, _, _ = env.contacts()
        if env.grip.opening(env.data) < 0.002 or not (left and right):
            raise TrialFailure("empty", f"opening {env.grip.opening(env.data) * 100:.1f} cm, contacts L={left} R={right}")

    def lift() -> None:
        wg, R = env._goal.wg, env._goal.R
        top = wg.position + np.array([0, 0, cfg.lift_height])
        env._run(env._plan_line(wg.position, top, R), cfg.t_lift,
                  watch=HoldingWatch(env, "slipped", allow_table_until_clear=True, z0=float(pos0[2])))
        env._lift_top = top
        _, _, table, _ = env.contacts()
        env._rise = float(env.object_pos()[2] - pos0[2])
        if env._rise < cfg.min_lift or table:
            raise TrialFailure("slipped", f"object rose {env._rise * 100:.1f} cm, on table={table}")

    def move() -> None:
        # Carry the object's centre (not the gripper's) over the drop point, as a
        # pick-and-place puts the object at its place.
        offset = env.tcp()[0][:2] - env.object_pos()[:2]
        env._above_drop = np.array([drop[0] + offset[0], drop[1] + offset[1], env._lift_top[2]])
        env._run(env._plan_line(env._lift_top, env._above_drop, env._goal.R), cfg.t_move,
                  watch=HoldingWatch(env, "dropped", allow_table_until_clear=False))

    def release() -> None:
        lower = max(0.0, env.object_lowest_z() - cfg.release_clearance)
        low = env._above_drop - np.array([0, 0, lower])
        R = env._goal.R
        if lower > 0.005:
            env._run(env._plan_line(env._above_drop, low, R), cfg.t_lower)
        env.drive.release(env.data)
        env._run([env.target], cfg.t_release)
        # Retreat straight up, so an object leaning on an open finger is let go too.
        env._run(env._plan_line(low, low + np.array([0, 0, cfg.retreat_height]), R), cfg.t_retreat)
        # Judged at rest, as a scene is: an object still rolling or tipping is not yet where it stays.
        resting = env.wait_until_at_rest(cfg.rest_time_cap)
        p = env.object_pos()
        off = float(np.hypot(p[0] - drop[0], p[1] - drop[1]))
        _, _, table, _ = env.contacts()
        if off > cfg.drop_radius or not table or env.object_lowest_z() > 0.01:
            raise TrialFailure("missed_drop", f"object at {off * 100:.1f} cm from the drop point, on table={table}"
                                              + ("" if resting else f", still moving after {cfg.rest_time_cap:g} s"))

    phases = [("pregrasp", pregrasp), ("approach", approach), ("close", close), ("lift", lift)]
    if not cfg.stop_after_lift:
        phases += [("move", move), ("release", release)]
    for name, fn in phases:
        env._phase(name, fn)
