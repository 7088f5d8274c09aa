"""The clutter protocol (`bench run --scene pile|packed`): scenes of several objects, cleared
attempt by attempt with the arm in the loop.

Per scene (a unit of bench.execution: one scene's attempts run in one worker, in order):
1. Draw the objects (bench.sim.clutter.draw_objects) and settle the scene (cached).
2. Round by round: observe (the robot parked, every present object in the mask; instance ids
   only in `meta`), plan, and execute the best reachable grasp with the full trial (approach,
   close, lift, move, drop: bench.sim.trial.clutter).
3. After the trial, every object is read where the trial left it: objects that the lift raised
   by `min_lift` and that rest within the drop radius of a drop point were carried off
   (`objects_cleared`); objects off the table, out of the camera's view or pushed into a drop
   zone without being carried were knocked off (`knocked_off`); both leave the scene. The rest
   settle in the robot-free model (the scene's rest test; no reset of the others) and that is
   the next round's scene. `pushed_m` is how far each object left on the table moved.
4. Stop when the table is clear, when the policy returns no grasp, after
   `max_consecutive_failures` (2: VGN's rule) attempts in a row that cleared nothing, or at
   the cap of attempts. The cap is 3N + 2 for N objects: under the two-in-a-row rule a scene
   can take at most two failed attempts before each clearing attempt and two at the end, so
   the cap never ends a scene that the rule would continue; it only stops a harness fault.

Scoring of an attempt: `success` when exactly one object was carried to the drop zone and the
trial succeeded on it; two or more objects carried off at once is a `double_pick` (not a
success; its objects are cleared all the same, and the summary counts double picks).
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from bench.errors import BenchError
from bench.execution import RunFolder, Task, UnitResult, execute, progress_bar
from bench.execution.executor import ExecConfig
from bench.graded_stats import bootstrap_interval
from bench.objects.asset import build_object
from bench.objects.sets import ObjectSpec
from bench.policy import Observation, Plan, call_policy, load_policy, single_thread_torch
from bench.provenance import package_versions
from bench.results.clutter import ATTEMPTS_FILE, SCENES_FILE  # one line per scene, its attempts inside
from bench.results.runs import OBSERVATIONS_DIR, PER_OBJECT_MD, format_rate
from bench.sim.clutter import (
    BodyHandles,
    ClutterConfig,
    ClutterScene,
    check_fits,
    clutter_model,
    clutter_seed,
    draw_objects,
    draw_spares,
    geoms_of_objects,
    packed_choice,
    place_objects,
    settled_clutter_scene,
)
from bench.sim.observation import save_observation
from bench.sim.scene import UnsettledScene, in_view, settle_bodies
from bench.sim.trial.clutter import ClutterTrialEnv
from bench.sim.trial.config import TrialResult
from bench.stats import wilson_interval

if TYPE_CHECKING:
    from bench.engine.benchmark import RunConfig

MAX_CONSECUTIVE_FAILURES = 2  # VGN's clutter-removal rule
CLUTTER_REASONS = ("double_pick",)  # an attempt's reasons beyond the single-object trial's


def attempt_cap(n_objects: int) -> int:
    """The most attempts a scene gets (module docstring: never binding under the 2-in-a-row rule)."""
    return 3 * n_objects + MAX_CONSECUTIVE_FAILURES


@dataclass
class SceneUnit:
    """What a worker needs for one scene: its index, seed and drawn objects (and, for a packed
    scene, the drawn objects passed over for lack of room)."""
    index: int
    seed: int
    specs: list[ObjectSpec] = field(default_factory=list)
    passed_over: list[str] = field(default_factory=list)


def clutter_pool(specs: list[ObjectSpec], clutter: ClutterConfig) -> tuple[list[ObjectSpec], dict[str, str], dict]:
    """The objects a clutter scene may draw, those left out with why (an object longer than the
    workspace, or one that cannot be simulated at all), and the built objects by id (built here,
    from the caches)."""
    pool, left_out, built = [], {}, {}
    for spec in specs:
        try:
            obj = build_object(spec)
            check_fits([obj], clutter)
        except BenchError as exc:
            left_out[spec.id] = str(getattr(exc, "problem", exc))
            continue
        pool.append(spec)
        built[spec.id] = obj
    return pool, left_out, built


def scene_units(seed: int, clutter: ClutterConfig, scenes: int, specs: list[ObjectSpec],
                built: dict | None = None) -> list[SceneUnit]:
    """Scenes 0..scenes-1 of a run seeded `seed`: each one's settling seed and drawn objects; a
    packed scene's drawn objects that find no room give way to spares (bench.sim.clutter.packed_choice)."""
    by_id = {s.id: s for s in specs}
    built = built or {}  # id -> SimObject already built (clutter_pool's)
    n = clutter.objects_per_scene
    units = []
    for i in range(scenes):
        drawn = draw_objects(list(by_id), n, seed, i)
        if clutter.kind != "packed":
            units.append(SceneUnit(i, clutter_seed(seed, i), [by_id[o] for o in drawn]))
            continue
        order = drawn + draw_spares(list(by_id), drawn, seed, i)
        # packed_choice decides in order, so a longer list repeats a shorter one's decisions: build the
        # spares only as far as they are needed
        for upto in (len(drawn) + 2 * n, len(order)):
            objs = [built[o] if o in built else build_object(by_id[o]) for o in order[:upto]]
            taken, passed = packed_choice(objs, n, clutter, clutter_seed(seed, i))
            if len(taken) == n:
                break
        units.append(SceneUnit(i, clutter_seed(seed, i), [by_id[order[k]] for k in taken],
                               [order[k] for k in passed if order[k] in drawn]))
    return units


def evaluate_attempt(env: ClutterTrialEnv, scene: ClutterScene, cfg: RunConfig) -> dict:
    """Where every present object ended (module docstring, 3): cleared, knocked off, lifted."""
    tc, half = cfg.trial, cfg.scene.table_half_size
    lifted = [i for i, h in enumerate(env.lift_heights) if h >= tc.min_lift and scene.present[i]]
    cleared, knocked = [], []
    for i in scene.remaining():
        p = env.data.xipos[env.object_bodies[i]]
        near_drop = min(float(np.hypot(p[0] - d[0], p[1] - d[1])) for d in tc.drop_points)
        on_table = p[2] > -0.01 and abs(p[0]) < half[0] and abs(p[1]) < half[1]
        if on_table and near_drop <= tc.drop_radius and i in lifted:
            cleared.append(i)  # carried there: lifted with the grasp and put down in the drop zone
        elif not on_table or not in_view(p, cfg.scene) or near_drop <= tc.drop_radius:
            knocked.append(i)  # off the table, out of view, or pushed into a drop zone
    return {"cleared": cleared, "knocked": knocked, "lifted": lifted}


def next_scene(env: ClutterTrialEnv, scene: ClutterScene, gone: list[int], model: mujoco.MjModel) -> ClutterScene:
    """The objects left on the table where the trial left them, settled without the robot."""
    present = [p and i not in gone for i, p in enumerate(scene.present)]
    pos = [env.data.qpos[a:a + 3].copy() for a in env.object_adrs]
    quat = [env.data.qpos[a + 3:a + 7] / np.linalg.norm(env.data.qpos[a + 3:a + 7]) for a in env.object_adrs]
    after = ClutterScene(scene.objs, scene.seed, pos, quat, present, True, 0.0, scene.attempts, scene.config,
                         scene.clutter)
    handles = BodyHandles.of(model, len(scene.objs))
    data = mujoco.MjData(model)
    place_objects(model, data, after, handles, geoms_of_objects(model, handles))
    left = after.remaining()
    if left:
        settled, t = settle_bodies(model, data, scene.config, [handles.bodies[i] for i in left],
                                   [np.concatenate(scene.objs[i].hulls) for i in left],
                                   [handles.dofs[i] for i in left])
        if not settled:
            raise UnsettledScene(f"the objects left after an attempt did not come to rest in "
                                 f"{scene.config.settle_time_cap:g} s")
        after.settle_time = t
    after.positions = [data.qpos[a:a + 3].copy() if present[i] else pos[i] for i, a in enumerate(handles.qpos)]
    after.quats = [data.qpos[a + 3:a + 7] / np.linalg.norm(data.qpos[a + 3:a + 7]) if present[i] else quat[i]
                   for i, a in enumerate(handles.qpos)]
    return after


def scene_models(cfg: RunConfig, objs: list) -> tuple[mujoco.MjModel, mujoco.MjModel | None]:
    """A scene's robot-free model, and for a pile the walled one it is dropped into (BenchError
    when the objects cannot fit the workspace)."""
    check_fits(objs, cfg.clutter)
    model = clutter_model(objs, cfg.scene)
    walled = clutter_model(objs, cfg.scene, cfg.clutter) if cfg.clutter.kind == "pile" else None
    return model, walled


def run_scene(cfg: RunConfig, unit: SceneUnit, policy, out: Path | None = None) -> tuple[dict, dict]:
    """Every attempt of one scene: (its record, its timings)."""
    t0 = time.perf_counter()
    objs = [build_object(s) for s in unit.specs]
    model, walled = scene_models(cfg, objs)
    ids = [o.spec.id for o in objs]
    base = {"scene": unit.index, "scene_seed": unit.seed, "objects": ids, "policy": cfg.policy, "robot": cfg.robot}
    if unit.passed_over:
        base["passed_over"] = unit.passed_over
    try:
        scene = settled_clutter_scene(objs, unit.seed, cfg.scene, cfg.clutter, model, walled)
    except UnsettledScene as exc:
        return {**base, "skipped": "unsettled", "detail": str(exc)}, {}
    t_settle = time.perf_counter() - t0
    env = ClutterTrialEnv(objs, cfg.scene, cfg.trial, alone_model=model)
    record, timings = play_scene(cfg, env, scene, model, policy, unit.index, out)
    timings["settle"] = round(t_settle, 5)
    return {**base, **record}, timings


class SceneRounds:
    """One settled clutter scene played attempt by attempt: the protocol's state between
    attempts (module docstring, 2-4). `observe()` gives the next observation, `attempt(plan)`
    executes a plan on it and applies the stop rules; `play_scene` drives it with a policy,
    the clutter Gymnasium environment (bench.gym) with the agent's actions.
    `model`: the scene's robot-free model, where what is left settles between attempts;
    `max_attempts`: stop after this many (a replay; default the cap)."""

    def __init__(self, cfg: RunConfig, env: ClutterTrialEnv, scene: ClutterScene, model: mujoco.MjModel,
                 index: int, out: Path | None = None, max_attempts: int | None = None,
                 privileged: bool = False) -> None:
        self.cfg, self.env, self.scene, self.model, self.out = cfg, env, scene, model, out
        self.unit = SceneUnit(index, scene.seed)
        self.ids = scene.ids
        self.cap = attempt_cap(len(self.ids)) if max_attempts is None else max_attempts
        self.privileged = privileged
        self.record = {"scene_settled": True, "drop_attempts": scene.attempts, "initial_poses": scene.poses(),
                       "attempts": []}
        self.timings: dict = {"attempts": []}
        self.stop: str | None = None  # why the scene ended; None while it goes on
        self._fails = 0
        self._obs = None
        self._started = 0.0
        self._check_end()

    @property
    def attempt_index(self) -> int:
        return len(self.record["attempts"])

    @property
    def done(self) -> bool:
        return self.stop is not None

    def _check_end(self) -> None:
        if self.stop is None and not self.scene.remaining():
            self.stop = "cleared"
        elif self.stop is None and self.attempt_index >= self.cap:
            self.stop = "attempt_cap"

    def seed(self) -> int:
        """The next attempt's planning seed."""
        return clutter_seed(self.unit.seed, self.attempt_index)

    def observe(self) -> Observation:
        """The next attempt's observation: the robot parked, every present object in view."""
        self._started = time.perf_counter()
        self.env.reset(self.scene)
        self._obs = self.env.observe(self.cfg.stereo)
        if self.out is not None:
            save_observation(self._obs, self.out / OBSERVATIONS_DIR, f"scene_{self.unit.index:04d}_{self.attempt_index}")
        return self._obs

    def policy_input(self):
        return self._obs.for_policy(self.cfg.allow_mask, privileged=self.privileged)

    def attempt(self, plan: Plan) -> dict:
        """Execute `plan` on the last observation; the attempt's record (also appended to the scene's)."""
        cfg, env, scene, ids, k = self.cfg, self.env, self.scene, self.ids, self.attempt_index
        before = [p.copy() for p in scene.positions]  # body origins, as next_scene's
        if plan.error:
            result = TrialResult(False, "policy_error", detail=plan.error)
        else:
            result = env.execute(plan.grasps, self._obs)
        moved = result.reason not in ("policy_error", "no_grasp", "unreachable")
        fate = evaluate_attempt(env, scene, cfg) if moved else {"cleared": [], "knocked": [], "lifted": []}
        cleared, knocked = fate["cleared"], fate["knocked"]
        if len(cleared) >= 2:
            success, reason = False, "double_pick"
        elif result.success and len(cleared) == 1:
            success, reason = True, None
        else:
            success, reason = False, result.reason or "missed_drop"
        try:
            after = next_scene(env, scene, cleared + knocked, self.model) if moved else scene
        except UnsettledScene as exc:
            after, self.stop = None, "unsettled"
            result.detail = f"{result.detail}; {exc}".strip("; ")
        left = after.remaining() if after is not None else []
        pushed = {ids[i]: round(float(np.linalg.norm(after.positions[i] - before[i])), 4) for i in left} \
            if after is not None else {}
        res = result.to_dict()
        attempt_timings = res.pop("timings", {})
        record = {
            "attempt": k, "seed": clutter_seed(self.unit.seed, k), "success": success, "reason": reason,
            "detail": res["detail"],
            "executed_index": res["executed_index"], "image_grasp": res["image_grasp"], "world_grasp": res["world_grasp"],
            "trial_reason": result.reason, "touched_first": ids[env.first_touch] if env.first_touch is not None else None,
            "target": ids[env.primary] if res["world_grasp"] is not None else None,
            "objects_lifted": [ids[i] for i in fate["lifted"]], "objects_cleared": [ids[i] for i in cleared],
            "knocked_off": [ids[i] for i in knocked], "pushed_m": pushed,
            "max_push_m": max(pushed.values(), default=0.0), "objects_left": len(left),
            "max_penetration_m": res["max_penetration_m"], "peak_contact_n": res["peak_contact_n"],
            "object_rise_m": res["object_rise_m"],
            "lost_at": res["lost_at"], "opening_clipped": res["opening_clipped"],
        }
        self.record["attempts"].append(record)
        self.timings["attempts"].append({"plan": round(plan.seconds, 5),
                                         "total": round(time.perf_counter() - self._started, 5), **attempt_timings})
        if after is None:
            return record
        self.scene = after
        self._fails = 0 if cleared else self._fails + 1
        if result.reason == "no_grasp":
            self.stop = "no_grasp"
        elif self._fails >= MAX_CONSECUTIVE_FAILURES:
            self.stop = "consecutive_failures"
        self._check_end()
        return record

    def finish(self) -> tuple[dict, dict]:
        """The scene's record (with its stop and counts) and its timings."""
        record = self.record
        record["stop"] = self.stop or "attempt_cap"
        record["cleared"] = sum(len(a["objects_cleared"]) for a in record["attempts"])
        record["knocked_off"] = sum(len(a["knocked_off"]) for a in record["attempts"])
        record["privileged"] = self.privileged
        return record, self.timings


def play_scene(cfg: RunConfig, env: ClutterTrialEnv, scene: ClutterScene, model: mujoco.MjModel, policy,
               index: int, out: Path | None = None, max_attempts: int | None = None) -> tuple[dict, dict]:
    """The attempts on one settled scene, round by round until a stop rule (SceneRounds), planned by `policy`."""
    rounds = SceneRounds(cfg, env, scene, model, index, out, max_attempts, bool(getattr(policy, "privileged", False)))
    while not rounds.done:
        rounds.observe()
        rounds.attempt(call_policy(policy, rounds.policy_input(), rounds.seed(), cfg.plan_time_limit_s))
    return rounds.finish()


def scene_key(record: dict) -> tuple[str, int]:
    return "scene", int(record["scene"])


class ClutterJob:
    """bench run's clutter work for bench.execution: a task per scene, one unit each."""

    def __init__(self, cfg: RunConfig, out: Path, save_observations: bool = True, policy_object=None) -> None:
        self.cfg, self.out, self.save_observations = cfg, out, save_observations
        self.policy_object = policy_object  # bench.api.evaluate's policy, sent to each worker (pickled)

    @property
    def name(self) -> str:
        return f"{self.cfg.policy} on {self.cfg.objects} {self.cfg.clutter.kind}"

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_")}

    def setup(self) -> None:
        self._policy = self.policy_object if self.policy_object is not None else load_policy(self.cfg.policy, self.cfg.policy_options)
        single_thread_torch()

    def open(self, task: Task) -> SceneUnit:
        return task.payload

    def run(self, ctx: SceneUnit, task: Task, unit: int) -> UnitResult:
        try:
            record, timings = run_scene(self.cfg, ctx, self._policy, self.out if self.save_observations else None)
        except BenchError as exc:
            return UnitResult({"scene": ctx.index, "scene_seed": ctx.seed, "objects": [s.id for s in ctx.specs],
                               "skipped": "rejected", "detail": str(getattr(exc, "problem", exc))},
                              messages=[f"scene {ctx.index}: {exc}"])
        return UnitResult(record, {"timings": timings, "worker_pid": os.getpid()})

    def crashed(self, task: Task, unit: int, detail: str) -> UnitResult:
        ctx: SceneUnit = task.payload
        return UnitResult({"scene": ctx.index, "scene_seed": ctx.seed, "objects": [s.id for s in ctx.specs],
                           "policy": self.cfg.policy, "robot": self.cfg.robot, "success": False,
                           "reason": "crashed", "detail": detail, "attempts": []})


def flatten_attempts(scenes: list[dict]) -> list[dict]:
    """attempts.jsonl: one record per attempt, each with its scene's index, seed and objects."""
    return [{"scene": s["scene"], "scene_seed": s["scene_seed"], "objects": s["objects"], **a}
            for s in scenes if "attempts" in s for a in s["attempts"]]


def summarize_clutter(scenes: list[dict], header: dict) -> dict:
    """Grasp success rate, declutter rate and attempts per cleared object, with 95% intervals
    (Wilson for the attempt rate; a bootstrap over scenes for the per-scene rates, since the
    objects of one scene are not independent); per object and per scene."""
    done = [s for s in scenes if "attempts" in s and s.get("reason") != "crashed"]
    crashed = [s for s in scenes if s.get("reason") == "crashed"]
    attempts = [a for s in done for a in s["attempts"]]
    succ = sum(a["success"] for a in attempts)
    # A scene whose objects did not come to rest after an attempt ended there by the harness's
    # doing, not the policy's: its attempts count, but not its declutter rate.
    whole = [s for s in done if s["stop"] != "unsettled"]
    n_obj = sum(len(s["objects"]) for s in whole)
    cleared = sum(s["cleared"] for s in whole)
    per_scene = [s["cleared"] / len(s["objects"]) for s in whole]
    first = [s["attempts"][0]["success"] for s in done if s["attempts"]]
    reasons: dict[str, int] = {}
    for a in attempts:
        if not a["success"]:
            reasons[a["reason"]] = reasons.get(a["reason"], 0) + 1
    per_object: dict[str, dict] = {}
    for s in done:
        for o in s["objects"]:
            row = per_object.setdefault(o, {"scenes": 0, "cleared": 0, "targeted": 0, "target_successes": 0})
            row["scenes"] += 1
        for a in s["attempts"]:
            for o in a["objects_cleared"]:
                per_object[o]["cleared"] += 1
            if a["target"] is not None:
                per_object[a["target"]]["targeted"] += 1
                per_object[a["target"]]["target_successes"] += int(a["success"])
    return {
        **header,
        "scenes": len(done), "crashed": len(crashed), "attempts": len(attempts), "successes": succ,
        "unsettled_after_attempt": len(done) - len(whole),
        "success_rate": succ / len(attempts) if attempts else 0.0,
        "success_ci95": list(wilson_interval(succ, len(attempts))) if attempts else [0.0, 1.0],
        "objects": n_obj, "cleared": cleared, "declutter_rate": cleared / n_obj if n_obj else 0.0,
        "declutter_ci95": list(bootstrap_interval(per_scene)),
        "attempts_per_cleared_object": sum(len(s["attempts"]) for s in whole) / cleared if cleared else None,
        "first_attempt_successes": sum(first), "first_attempt_rate": sum(first) / len(first) if first else 0.0,
        "first_attempt_ci95": list(wilson_interval(sum(first), len(first))) if first else [0.0, 1.0],
        "double_picks": sum(a["reason"] == "double_pick" for a in attempts),
        "knocked_off": sum(len(a["knocked_off"]) for a in attempts),
        "failure_reasons": dict(sorted(reasons.items())),
        "stops": {k: sum(s["stop"] == k for s in done) for k in sorted({s["stop"] for s in done})},
        "per_object": dict(sorted(per_object.items())),
        "per_scene": [{"scene": s["scene"], "objects": len(s["objects"]), "cleared": s["cleared"],
                       "attempts": len(s["attempts"]), "stop": s["stop"]} for s in done],
    }


def clutter_table(summary: dict) -> str:
    """per_object.md of a clutter run: the run's rates, then one row per object."""
    s = summary
    lines = [f"# {s['policy']} on {s['objects_set']} ({s['scene_kind']}, {s['objects_per_scene']} objects, "
             f"{s['robot']}{', privileged' if s.get('privileged') else ''})", "",
             f"- grasp success: {format_rate(s['successes'], s['attempts'], s['success_ci95'])} of attempts",
             f"- declutter: {s['cleared']}/{s['objects']} objects ({100 * s['declutter_rate']:.1f}%, 95% CI "
             f"{100 * s['declutter_ci95'][0]:.1f}-{100 * s['declutter_ci95'][1]:.1f}%) over "
             f"{s['scenes'] - s.get('unsettled_after_attempt', 0)} scenes"
             + (f" ({s['unsettled_after_attempt']} more ended when their objects did not come to rest after an "
                "attempt: left out)" if s.get("unsettled_after_attempt") else ""),
             f"- first attempt: {format_rate(s['first_attempt_successes'], s['scenes'], s['first_attempt_ci95'])}",
             "- attempts per cleared object: "
             + (f"{s['attempts_per_cleared_object']:.2f}" if s['attempts_per_cleared_object'] else "-"),
             f"- double picks: {s['double_picks']}, knocked off the table: {s['knocked_off']}",
             f"- failures: {', '.join(f'{k} {v}' for k, v in s['failure_reasons'].items()) or 'none'}", "",
             "| object | scenes | cleared | aimed at | aimed and succeeded |", "|---|---|---|---|---|"]
    for o, row in s["per_object"].items():
        lines.append(f"| {o} | {row['scenes']} | {row['cleared']} | {row['targeted']} | {row['target_successes']} |")
    return "\n".join(lines) + "\n"


def run_clutter(cfg: RunConfig, specs: list[ObjectSpec], out: Path, config_doc: dict, identity,
                show_progress: bool = True, save_observations: bool = True,
                execution: ExecConfig | None = None, policy_object=None) -> dict:
    """Run (or resume) a clutter benchmark into `out`; returns the summary. `policy_object`: a
    policy given as an object (bench.api.evaluate) rather than by cfg.policy's name."""
    execution = execution or ExecConfig()
    if cfg.scenes < 1:
        raise BenchError(f"--scenes {cfg.scenes}: give at least 1")
    if cfg.graded is not None or cfg.trial.replan_hz > 0 or cfg.trial.nudge != "none":
        raise BenchError("--repeats, --friction-grade, --replan-hz and --nudge apply to single-object scenes only "
                         "(--scene single)")
    pool, left_out, built = clutter_pool(specs, cfg.clutter)
    if left_out:
        print(f"left out of the clutter scenes ({len(left_out)} of {len(specs)} objects, listed in summary.json): "
              + "; ".join(left_out.values()), file=sys.stderr)
    units = scene_units(cfg.seed, cfg.clutter, cfg.scenes, pool, built)
    policy = policy_object if policy_object is not None else load_policy(cfg.policy, cfg.policy_options)
    folder = RunFolder(out, config_doc, identity, records=SCENES_FILE, extras="timings.jsonl")
    finished = folder.open()
    job = ClutterJob(cfg, out, save_observations, policy_object)
    tasks = [Task(f"scene-{u.index}", u, (u.index,)) for u in units if ("scene", u.index) not in finished]
    order = [("scene", u.index) for u in units]
    bar = progress_bar(len(order), len(order) - len(tasks), job.name, "scene", show_progress)
    t0 = time.perf_counter()
    try:
        stats = execute(job, tasks, execution, lambda task, unit, res: folder.append(res.record, res.extra), bar)
    finally:
        folder.close()
        bar.close()
    rows = folder.finalize(order)
    (out / ATTEMPTS_FILE).write_text("".join(json.dumps(a) + "\n" for a in flatten_attempts(rows)))
    skipped = [{k: r[k] for k in ("scene", "scene_seed", "objects", "detail")} for r in rows if "skipped" in r]
    header = {"metric_name": "Clutter removal", "policy": cfg.policy, "policy_options": cfg.policy_options,
              "objects_set": cfg.objects, "scene_kind": cfg.clutter.kind,
              "objects_per_scene": cfg.clutter.objects_per_scene, "robot": cfg.robot, "seed": cfg.seed,
              "allow_mask": cfg.allow_mask, "privileged": bool(getattr(policy, "privileged", False)),
              "config": config_doc, "versions": package_versions(), **folder.provenance(),
              "skipped_scenes": skipped, "left_out_objects": left_out}
    summary = summarize_clutter([r for r in rows if "skipped" not in r], header)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / PER_OBJECT_MD).write_text(clutter_table(summary))
    (out / "timings.json").write_text(json.dumps({"this_run": {"wall_s": round(time.perf_counter() - t0, 2),
                                                               "scenes_run": stats.units,
                                                               "execution": execution.describe()}}, indent=2) + "\n")
    return summary


class RecordedGrasps:
    """A stand-in policy for a replay: attempt k gets the grasp that attempt k of the run
    executed (its `image_grasp`, at full precision), none where it executed none, and the
    run's error where the policy failed."""

    def __init__(self, attempts: list[dict], privileged: bool) -> None:
        self.attempts, self.k, self.privileged = attempts, 0, privileged

    def plan(self, obs) -> list:
        from bench.grasp import Rectangle

        a = self.attempts[self.k]
        self.k += 1
        if a["reason"] == "policy_error":
            raise RuntimeError(a["detail"])
        g = a["image_grasp"]
        if g is None:
            return []
        return [Rectangle(g["x"], g["y"], g["theta_deg"], g["opening"], g["jaw"], g["score"])]


# Attempt fields that say how the grasp reached the trial, not what the trial did (bench replay's rule).
NOT_REPLAYED = ("executed_index",)


def replay_attempt(run_dir: Path, scene_index: int, attempt: int) -> dict:
    """Scene `scene_index` of a clutter run again, from its folder alone: the recorded grasps
    of its attempts 0..attempt-1 bring the table to where attempt `attempt` started, and that
    attempt's grasp is executed there; returns the new and the stored record and the fields
    that differ (none when the replay is exact)."""
    from dataclasses import replace

    from bench.engine.benchmark import run_config_from_doc
    from bench.objects.sets import resolve_set
    from bench.results.runs import read_json, read_trials

    run_dir = Path(run_dir)
    stored = next((r for r in read_trials(run_dir / SCENES_FILE) if r.get("scene") == scene_index), None)
    if stored is None or "attempts" not in stored:
        raise BenchError(f"{run_dir}: no scene {scene_index} with attempts (skipped, crashed or not run)")
    if not 0 <= attempt < len(stored["attempts"]):
        raise BenchError(f"{run_dir}: scene {scene_index} has attempts 0 to {len(stored['attempts']) - 1}")
    doc = read_json(run_dir / "config.json")
    cfg = run_config_from_doc(doc)
    cfg = replace(cfg, trial=replace(cfg.trial, robot=cfg.robot))
    by_id = {s.id: s for s in resolve_set(cfg.objects, cfg.units)}
    unit = SceneUnit(scene_index, stored["scene_seed"], [by_id[i] for i in stored["objects"]])
    objs = [build_object(s) for s in unit.specs]
    model, walled = scene_models(cfg, objs)
    scene = settled_clutter_scene(objs, unit.seed, cfg.scene, cfg.clutter, model, walled)
    env = ClutterTrialEnv(objs, cfg.scene, cfg.trial, alone_model=model)
    policy = RecordedGrasps(stored["attempts"], bool(stored.get("privileged")))
    record, _ = play_scene(cfg, env, scene, model, policy, scene_index, max_attempts=attempt + 1)
    if len(record["attempts"]) <= attempt:
        raise BenchError(f"the replay stopped after {len(record['attempts'])} attempts, before attempt {attempt}")
    new, old = record["attempts"][attempt], stored["attempts"][attempt]
    skip = set(NOT_REPLAYED) | ({"detail"} if old["reason"] == "policy_error" else set())  # the error's words
    def plain(v):  # the grasp's type: a replay executes the recorded rectangle (bench replay's rule)
        return {k: x for k, x in v.items() if k != "kind"} if isinstance(v, dict) else v

    differ = [k for k in old if k not in skip and plain(new.get(k)) != plain(old[k])]
    return {"replayed": new, "stored": old, "differences": differ}
