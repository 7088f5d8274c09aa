"""IK shoot-out on the UR5: the project's UR5.solve against dm_control's qpos_from_site_pose.

Targets come from a trials.jsonl's `world_grasp` records: per grasp, the pre-grasp pose
(position - approach * 0.10) seeded from HOME and the grasp pose seeded from the pre-grasp
solution of UR5.solve (HOME if it had none), so both solvers get the same (target, seed)
pairs. Both try the grasp rotation nearer the seed's first, then its half-turn flip about
the approach axis (the same parallel grasp). Every answer is re-checked with mj_kinematics:
solved = TCP within 1e-3 m and 1e-2 rad (geodesic angle) of the rotation or its flip,
whatever the solver claims. Reported per solver: claimed and verified solve rate, answers
outside jnt_range, ms per solve (median and mean of one sweep; the median over `--repeats`
sweeps), and the median joint-space distance of the verified solutions from their seed.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # single thread (only effective before numpy loads)

import argparse
import json
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from bench.grasp import WorldGrasp
from bench.objects.sets import resolve_set
from bench.sim.object_sim import ObjectSim
from bench.sim.robot.ur5 import HOME, JOINTS
from bench.sim.scene import SceneConfig
from bench.sim.trial import TrialConfig, TrialEnv

TOL_POS, TOL_ROT = 1e-3, 1e-2
PREGRASP = 0.10
FLIP = np.diag([-1.0, -1.0, 1.0])  # half a turn about the approach (gripper z)
Solver = Callable[[np.ndarray, np.ndarray, np.ndarray], "np.ndarray | None"]


@dataclass(frozen=True)
class Target:
    position: np.ndarray
    rotation: np.ndarray
    seed: np.ndarray


def load_grasps(path: str, n: int) -> list[WorldGrasp]:
    """The first `n` world grasps of a trials.jsonl (trials without one are skipped)."""
    out: list[WorldGrasp] = []
    with open(path) as f:
        for line in f:
            wg = json.loads(line).get("world_grasp")
            if wg:
                out.append(WorldGrasp(np.array(wg["position"]), np.array(wg["approach"]), np.array(wg["axis"]),
                                      wg["opening_m"], wg["jaw_m"]))
            if len(out) == n:
                break
    return out


def make_targets(env: TrialEnv, grasps: list[WorldGrasp]) -> list[Target]:
    """Pre-grasp from HOME, then grasp from UR5.solve's pre-grasp answer (HOME if none)."""
    out: list[Target] = []
    for wg in grasps:
        R = wg.rotation()
        pre = wg.position - wg.approach * PREGRASP
        q_pre = env.robot.solve(env.model, pre, R, HOME)
        out += [Target(pre, R, HOME.copy()), Target(wg.position, R, HOME.copy() if q_pre is None else q_pre)]
    return out


def nearer_first(R_seed: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, flip) ordered as UR5.solve orders them: the one nearer the seed's TCP rotation first."""
    flipped = R @ FLIP
    return (R, flipped) if np.trace(R_seed.T @ R) >= np.trace(R_seed.T @ flipped) else (flipped, R)


def dm_control_solver(model: mujoco.MjModel, qadr: np.ndarray, max_steps: int, tol: float,
                      rot_weight: float) -> Solver:
    """qpos_from_site_pose on the same compiled model, in place on one Physics; the seed is
    written to its qpos before each try."""
    try:
        from absl import logging as absl_logging
        from dm_control import mujoco as dm_mujoco
        from dm_control.mujoco import wrapper
        from dm_control.utils.inverse_kinematics import qpos_from_site_pose
    except ImportError:
        raise SystemExit("dm_control is not installed: pip install dm-control (a 1.0.x accepting this mujoco)")
    absl_logging.set_verbosity(absl_logging.ERROR)  # no "failed to converge" line per miss
    physics = dm_mujoco.Physics.from_model(wrapper.MjModel(model))  # wraps `model` itself, no copy
    data, site = physics.data.ptr, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    joints, quat = list(JOINTS), np.zeros(4)

    def solve(position: np.ndarray, rotation: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
        data.qpos[qadr] = seed
        mujoco.mj_kinematics(model, data)
        for R in nearer_first(data.site_xmat[site].reshape(3, 3).copy(), rotation):
            data.qpos[qadr] = seed
            mujoco.mju_mat2Quat(quat, R.ravel())
            r = qpos_from_site_pose(physics, "tcp", target_pos=position, target_quat=quat, joint_names=joints,
                                    tol=tol, rot_weight=rot_weight, max_steps=max_steps, inplace=True)
            if r.success:
                return np.array(r.qpos[qadr])
        return None
    return solve


def pose_error(model: mujoco.MjModel, data: mujoco.MjData, qadr: np.ndarray, site: int,
               q: np.ndarray, target: Target) -> tuple[float, float]:
    """(m, rad) from the TCP at q to the target, the rotation error to the nearer of R and its flip."""
    data.qpos[qadr] = q
    mujoco.mj_kinematics(model, data)
    Rq = data.site_xmat[site].reshape(3, 3)
    angles = [np.arccos(np.clip((np.trace(R.T @ Rq) - 1) / 2, -1, 1)) for R in (target.rotation, target.rotation @ FLIP)]
    return float(np.linalg.norm(data.site_xpos[site] - target.position)), float(min(angles))


def sweep(solver: Solver, targets: list[Target]) -> tuple[list[np.ndarray | None], list[float]]:
    answers, ms = [], []
    for t in targets:
        t0 = time.perf_counter()
        answers.append(solver(t.position, t.rotation, t.seed))
        ms.append((time.perf_counter() - t0) * 1e3)
    return answers, ms


def evaluate(name: str, solver: Solver, env: TrialEnv, targets: list[Target], qadr: np.ndarray,
             repeats: int) -> dict:
    model, check = env.model, mujoco.MjData(env.model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINTS]
    lo, hi = model.jnt_range[jids, 0], model.jnt_range[jids, 1]
    runs = [sweep(solver, targets) for _ in range(repeats)]
    answers = runs[0][0]
    solved, outside, dist = 0, 0, []
    for q, t in zip(answers, targets):
        if q is None:
            continue
        e_pos, e_rot = pose_error(model, check, qadr, site, q, t)
        outside += bool(np.any(q < lo) or np.any(q > hi))
        if e_pos < TOL_POS and e_rot < TOL_ROT:
            solved += 1
            dist.append(float(np.linalg.norm(q - t.seed)))
    n = len(targets)
    return {"solver": name, "targets": n, "claimed": sum(q is not None for q in answers), "solved": solved,
            "solve_rate": solved / n, "limit_violations": outside,
            "median_ms": statistics.median(statistics.median(ms) for _, ms in runs),
            "mean_ms": statistics.median(statistics.fmean(ms) for _, ms in runs),
            "median_seed_dist_rad": statistics.median(dist) if dist else None}


def table(rows: list[dict]) -> str:
    lines = ["| solver | solved (verified) | claimed | outside jnt_range | median ms | mean ms | median joint distance from the seed (rad) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        d = "-" if r["median_seed_dist_rad"] is None else f"{r['median_seed_dist_rad']:.3f}"
        lines.append(f"| {r['solver']} | {r['solved']}/{r['targets']} ({100 * r['solve_rate']:.1f}%) | {r['claimed']} | "
                     f"{r['limit_violations']} | {r['median_ms']:.3f} | {r['mean_ms']:.3f} | {d} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", default="results/baselines/centroid_ycb_ur5/trials.jsonl")
    ap.add_argument("--targets", type=int, default=500, help="pre-grasp + grasp targets (two per trial)")
    ap.add_argument("--repeats", type=int, default=3, help="timed sweeps per solver (median reported)")
    ap.add_argument("--dm-steps", type=int, nargs="+", default=[100, 1000], help="dm_control max_steps values")
    ap.add_argument("--dm-tol", type=float, default=TOL_POS, help="dm_control tol on |e_pos| + rot_weight |e_rot|")
    ap.add_argument("--dm-rot-weight", type=float, default=TOL_POS / TOL_ROT)
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args(argv)
    env = ObjectSim.open(resolve_set("shapes")[0], SceneConfig(), TrialConfig(robot="ur5")).env()
    targets = make_targets(env, load_grasps(args.trials, (args.targets + 1) // 2))[:args.targets]
    qadr = np.array([env.model.jnt_qposadr[mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINTS])
    solvers: list[tuple[str, Solver]] = [("UR5.solve (LM, 200 it)", lambda p, R, s: env.robot.solve(env.model, p, R, s))]
    for steps in args.dm_steps:
        solvers.append((f"dm_control ({steps} steps, tol {args.dm_tol:g}, rot_weight {args.dm_rot_weight:g})",
                        dm_control_solver(env.model, qadr, steps, args.dm_tol, args.dm_rot_weight)))
    rows = [evaluate(name, s, env, targets, qadr, args.repeats) for name, s in solvers]
    print(table(rows))
    if args.out:
        from importlib.metadata import version
        meta = {"trials": args.trials, "mujoco": mujoco.__version__, "dm_control": version("dm_control"),
                "tol_pos": TOL_POS, "tol_rot": TOL_ROT, "repeats": args.repeats}
        with open(args.out, "w") as f:
            json.dump({"meta": meta, "results": rows}, f, indent=2)


if __name__ == "__main__":
    main()
