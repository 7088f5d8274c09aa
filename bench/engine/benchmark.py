"""The benchmark's engine (`bench run`, bench.api.evaluate): every object of a set in K stable
poses, one closed-loop trial each, into a run folder that resumes; scenes of several objects go
to bench.engine.clutter."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from bench.data.splits import SPLITS_FILE, read_splits, split_members
from bench.errors import BenchError
from bench.execution import ExecConfig, RunFolder, Task, UnitResult, execute, progress_bar
from bench.execution.folder import config_doc as to_doc
from bench.execution.folder import config_from_doc, with_defaults
from bench.execution.backends import ask_parent
from bench.grasp import Grasp
from bench.objects.sets import ObjectSpec, resolve_set
from bench.policy import (  # single_thread_torch: moved there, imported from here too
    Observation,
    PolicyInput,
    call_policy,
    call_policy_batch,
    load_policy,
    single_thread_torch,
)
from bench.provenance import package_versions
from bench.results.runs import (
    OBSERVATIONS_DIR,
    TIMINGS_FILE,
    TIMINGS_SUMMARY_FILE,
    TRIALS_FILE,
    VIDEOS_DIR,
    read_trials,
    trial_stem,
)
from bench.results.summary import summarize, write_summary, write_tables
from bench.sim.clutter import ClutterConfig
from bench.sim.stereo import StereoHead
from bench.sim.observation import save_observation  # noqa: F401  (moved there; imported from here too)
from bench.sim.object_sim import ObjectSim
from bench.sim.scene import SceneConfig, UnsettledScene, scene_seed
from bench.sim.trial import FAILURE_REASONS, TrialConfig, TrialEnv, TrialResult
from bench.sim.trial.config import LEGACY_FIELDS
from bench.sim.trial.graded import GradedConfig, PerturbConfig, grade_trial
from bench.sim.video import VIDEO_MODES, TrialVideo


@dataclass(frozen=True)
class RunConfig:
    policy: str = "centroid"
    policy_options: dict[str, str] = field(default_factory=dict)  # --policy-opt KEY=VALUE
    objects: str = "ycb"
    split: str | None = None  # "DATA_DIR:NAME": only the objects of that data set's object-wise split
    units: str | None = None  # a folder's units or sizing profile (bench.objects.sets); None: its declaration
    poses: int = 5
    seed: int = 0
    robot: str = "ur5"
    limit: int = 0
    allow_mask: bool = True  # Jacquard ships masks; recorded with every result
    # A plan that takes longer fails that trial with policy_error (wall clock, so it depends
    # on the machine; far above any shipped policy's ~0.1 s). 0: no limit.
    plan_time_limit_s: float = 60.0
    scene: SceneConfig = field(default_factory=SceneConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    # --repeats, --perturb, --friction-grade (bench.sim.trial.graded); None: the one-shot
    # trial, and then not in config.json, so one-shot runs and their folders are unchanged.
    graded: GradedConfig | None = None
    # --scene pile|packed (bench.engine.clutter): scenes of several objects, cleared attempt by
    # attempt; None: single-object scenes, and then neither field is in config.json, so
    # single-object runs and their folders are unchanged.
    clutter: ClutterConfig | None = None
    scenes: int = 0  # --scenes: how many seeded clutter scenes
    # --depth stereo: the camera profile's stereo head (bench.sim.stereo) measures the depth the
    # policy sees; None: perfect depth, and then not in config.json, so those runs are unchanged.
    stereo: StereoHead | None = None


def run_config_from_doc(doc: dict) -> RunConfig:
    """The RunConfig a run folder's config.json holds (single-object or clutter): fields added
    later at the values older runs had (LEGACY_FIELDS) or at their defaults. The one decoder of
    a run's config (replays, bench.api)."""
    defaults = to_doc(RunConfig())
    return config_from_doc(RunConfig, with_defaults(with_defaults(doc, LEGACY_FIELDS), defaults))


def run_one(env: TrialEnv, scene, policy, seed: int, allow_mask: bool,
            on_observation: Callable[[Observation], None] | None = None,
            plan_time_limit_s: float = 0.0, on_phase: Callable[[str], None] | None = None,
            graded: GradedConfig | None = None, stereo: StereoHead | None = None) -> TrialResult:
    """Observe, plan and execute one trial; the policy's failures (an exception, or a plan
    over `plan_time_limit_s`) are recorded, not raised. `on_phase(name)`: after each phase.
    `graded` (repeats, friction grading): the same plan executed again afterwards
    (bench.sim.trial.graded); the nominal execution stays the trial's verdict."""
    t0 = time.perf_counter()
    env.reset(scene)
    obs = env.observe(stereo, cached=True)  # the same start in every run on these scenes
    if on_observation is not None:
        on_observation(obs)
    t_render = time.perf_counter() - t0
    plan = call_policy(policy, obs.for_policy(allow_mask), seed, plan_time_limit_s)
    if plan.error:
        result = TrialResult(False, "policy_error", detail=plan.error, timings={"render": t_render, "plan": plan.seconds})
        if graded is not None and graded.active:
            result.graded = grade_trial(env, scene, obs, [], result, graded)  # nothing to execute again
        return result
    replan = (lambda wrist: call_policy(policy, wrist.for_policy(allow_mask))) if env.cfg.replan_hz > 0 else None
    result = env.execute(plan.grasps, obs, on_phase=on_phase, replan=replan)
    result.timings = {"render": round(t_render, 5), "plan": round(plan.seconds, 5), **result.timings}
    if graded is not None and graded.active:
        t1 = time.perf_counter()
        result.graded = grade_trial(env, scene, obs, plan.grasps, result, graded, replan)
        result.timings["graded"] = round(time.perf_counter() - t1, 5)
    return result


def trial_record(cfg: RunConfig, spec: ObjectSpec, pose: int, seed: int, scene, result: TrialResult,
                 asset_hash: str = "") -> dict:
    return {"object": spec.id, "asset_hash": asset_hash, "pose": pose, "scene_seed": seed, "policy": cfg.policy,
            "robot": cfg.robot,
            "scene_settled": scene.settled, "drop_attempts": scene.attempts, "object_pose": scene.pose_dict(),
            **result.to_dict()}


def objects_of_split(specs: list[ObjectSpec], split: str) -> list[ObjectSpec]:
    """The specs whose objects are in `DATA_DIR:NAME`, the object-wise split NAME (train, val,
    test) of a data set made by `bench dataset` (its splits.json)."""
    folder, sep, name = split.rpartition(":")
    path = Path(folder) / SPLITS_FILE
    if not sep or not path.is_file():
        raise BenchError(f"--split {split!r}: expected DATA_DIR:NAME with DATA_DIR/{SPLITS_FILE}")
    wanted = split_members(read_splits(Path(folder)), "object_wise", "objects", name, path)
    chosen = [s for s in specs if s.id in wanted]
    if not chosen:
        raise BenchError(f"{path}: none of the '{name}' objects is in this object set")
    return chosen


def _identity(config: dict) -> dict:
    """What every trial depends on; --limit and --poses only choose which trials exist, so a
    run can be extended in place."""
    return {k: v for k, v in config.items() if k not in ("limit", "poses", "split", "scenes")}


def resident_mb() -> float:
    """This process's resident memory now (Linux /proc; 0 elsewhere), for timings.jsonl."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return 0.0
    return round(pages * os.sysconf("SC_PAGE_SIZE") / 2**20, 1)


@dataclass
class _ObjectTrials:
    """A worker's models for one object, reused across its poses (or why it was rejected)."""
    sim: ObjectSim | None = None
    rejected: str = ""


class _PlanByParent:
    """A worker's stand-in for the policy when the parent holds it (TrialJob.shared_planner)."""

    def __init__(self) -> None:
        self.seed: int | None = None

    def reset(self, seed: int) -> None:
        self.seed = seed

    def plan(self, obs: PolicyInput) -> list[Grasp]:
        kind, value = ask_parent((self.seed, obs))
        if kind == "error":
            raise RuntimeError(value)
        return value


@dataclass
class PlannerStats:
    requests: int = 0
    batches: int = 0
    largest_batch: int = 0


@dataclass
class TrialJob:
    """`bench run`'s work for bench.execution: a task per object, a unit per pose.

    With `shared_planner`, workers only simulate and render: every plan is asked of the one
    policy the parent holds (a network on the GPU), and the requests that arrive together
    go to the policy's `plan_batch(inputs, seeds)` at once when it has one."""
    cfg: RunConfig
    out: Path
    save_observations: bool = True
    video: str = "none"
    shared_planner: bool = False
    policy_object: object = None  # a policy given as an object (bench.api.evaluate), sent to each worker

    @property
    def name(self) -> str:
        return f"{self.cfg.policy} on {self.cfg.objects}"

    def __getstate__(self) -> dict:  # what a worker is sent: the config, not the loaded policy
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_")}

    def setup(self) -> None:
        if self.shared_planner:
            self._policy = _PlanByParent()
        else:
            self._policy = self.policy_object if self.policy_object is not None else load_policy(self.cfg.policy, self.cfg.policy_options)
            single_thread_torch()  # after loading: a policy may set its own thread count
        self._recorder = TrialVideo() if self.video != "none" else None
        self._units_run = 0  # this worker's trials so far (timings.jsonl: memory over a run)

    def open(self, task: Task) -> _ObjectTrials:
        spec: ObjectSpec = task.payload
        try:
            sim = ObjectSim.open(spec, self.cfg.scene, self.cfg.trial)
            sim.env().on_step = self._recorder
        except BenchError as exc:
            return _ObjectTrials(rejected=str(getattr(exc, "problem", exc)))
        return _ObjectTrials(sim)

    def _skip(self, spec: ObjectSpec, pose: int, why: str, detail: str) -> UnitResult:
        seed = scene_seed(self.cfg.seed, spec.id, pose)
        return UnitResult({"object": spec.id, "pose": pose, "scene_seed": seed, "skipped": why, "detail": detail})

    def run(self, ctx: _ObjectTrials, task: Task, pose: int) -> UnitResult:
        spec, cfg = task.payload, self.cfg
        if ctx.rejected:
            res = self._skip(spec, pose, "rejected", ctx.rejected)
            res.messages = [f"rejected {spec.id}: {ctx.rejected}"] if pose == task.units[0] else []
            return res
        seed = scene_seed(cfg.seed, spec.id, pose)
        t0 = time.perf_counter()
        try:
            scene = ctx.sim.scene(seed)
        except UnsettledScene as exc:  # reported and skipped: never observed in motion
            return self._skip(spec, pose, "unsettled", str(exc))
        except BenchError as exc:
            return self._skip(spec, pose, "rejected", str(exc))
        t_settle = time.perf_counter() - t0
        name = trial_stem(spec.id, pose)
        env, recorder = ctx.sim.env(), self._recorder
        obs_dir = self.out / OBSERVATIONS_DIR if self.save_observations else None

        def on_observation(o: Observation) -> None:
            if obs_dir is not None:
                save_observation(o, obs_dir, name)
            if recorder is not None:
                recorder.start(env)

        result = run_one(env, scene, self._policy, seed, cfg.allow_mask, on_observation=on_observation,
                         plan_time_limit_s=cfg.plan_time_limit_s, graded=cfg.graded, stereo=cfg.stereo)
        if recorder is not None and (self.video == "all" or not result.success):
            recorder.write(self.out / VIDEOS_DIR / f"{name}.mp4")
        assert result.success or result.reason in FAILURE_REASONS
        timings = {"settle": round(t_settle, 5), **result.timings}
        result.timings = {}
        record = trial_record(cfg, spec, pose, seed, scene, result, ctx.sim.asset_hash)
        del record["timings"]  # not a function of the config: they go to timings.jsonl
        self._units_run += 1
        return UnitResult(record, {"timings": timings, "worker_pid": os.getpid(), "worker_unit": self._units_run,
                                   "rss_mb": resident_mb()})

    def hold_policy(self, policy) -> None:
        """In the parent: the policy serve() plans with (the one run_benchmark loaded)."""
        self._served = policy
        single_thread_torch()  # as in a worker (on a GPU it changes nothing)
        self.planner_stats = PlannerStats()

    def serve(self, payloads: list[tuple[int | None, PolicyInput]]) -> list[tuple[str, object]]:
        """In the parent: plans for the workers' (seed, input) requests, in one batch when
        the policy has plan_batch; an exception is returned for its trial's policy_error."""
        policy, stats = self._served, self.planner_stats
        stats.requests += len(payloads)
        stats.batches += 1
        stats.largest_batch = max(stats.largest_batch, len(payloads))
        plans = call_policy_batch(policy, [o for _, o in payloads], [s for s, _ in payloads])
        return [("error", p.error) if p.error else ("ok", p.grasps) for p in plans]

    def crashed(self, task: Task, pose: int, detail: str) -> UnitResult:
        spec = task.payload
        result = TrialResult(False, "crashed", detail=detail)
        record = {"object": spec.id, "asset_hash": "", "pose": pose,
                  "scene_seed": scene_seed(self.cfg.seed, spec.id, pose), "policy": self.cfg.policy,
                  "robot": self.cfg.robot, "scene_settled": None, "drop_attempts": None, "object_pose": None,
                  **result.to_dict()}
        del record["timings"]
        return UnitResult(record)


def select_objects(cfg: RunConfig) -> list[ObjectSpec]:
    specs = resolve_set(cfg.objects, cfg.units)
    if cfg.split:
        specs = objects_of_split(specs, cfg.split)
    return specs[: cfg.limit] if cfg.limit else specs


def run_benchmark(cfg: RunConfig, out: Path, show_progress: bool = True, save_observations: bool = True,
                  video: str = "none", execution: ExecConfig | None = None, shared_planner: bool = False,
                  policy_object=None) -> dict:
    """Run (or resume) a benchmark into `out`; returns the summary. With save_observations,
    each trial's observation goes to out/observations/<object>_<pose>.jpg; with video
    "failures" or "all", a side-camera MP4 of those trials to out/videos/<object>_<pose>.mp4.
    Neither changes a trial (they only render), so neither is part of the run's config, and
    nor is `execution` (workers, backend): the files are the same for any of them.
    `shared_planner`: the parent holds the policy and plans for every worker (TrialJob).
    `policy_object`: a policy object to run instead of loading cfg.policy by name (it must
    pickle to reach the workers; cfg.policy is then only the name the records carry)."""
    if video not in VIDEO_MODES:
        raise BenchError(f"--video must be one of {', '.join(VIDEO_MODES)}, got {video!r}")
    execution = execution or ExecConfig()
    if cfg.trial.robot != cfg.robot:
        cfg = replace(cfg, trial=replace(cfg.trial, robot=cfg.robot))
    specs = select_objects(cfg)
    policy = policy_object if policy_object is not None else load_policy(cfg.policy, cfg.policy_options)  # here too: a bad name fails at once
    out = Path(out).resolve()
    if cfg.graded is not None:
        try:
            cfg.graded.validate()
        except ValueError as exc:
            raise BenchError(str(exc)) from None
        if cfg.graded == GradedConfig():
            cfg = replace(cfg, graded=None)  # --repeats 1 without grading: the one-shot run itself
    config_doc = to_doc(cfg)
    if cfg.graded is None:
        del config_doc["graded"]
    if cfg.stereo is None:
        del config_doc["stereo"]
    if cfg.clutter is None:
        del config_doc["clutter"], config_doc["scenes"]
    else:
        from bench.engine.clutter import run_clutter

        return run_clutter(cfg, specs, out, config_doc, _identity, show_progress, save_observations, execution,
                           policy_object)
    folder = RunFolder(out, config_doc, _identity, records=TRIALS_FILE, extras=TIMINGS_FILE,
                       legacy_fields=LEGACY_FIELDS)
    finished = folder.open()
    for stale in [*out.glob(f"{OBSERVATIONS_DIR}/*.tmp.jpg"), *out.glob(f"{VIDEOS_DIR}/*.tmp.mp4")]:
        stale.unlink()  # half-written by a worker that was killed (bench.cache.write_atomic's names)
    if shared_planner and execution.backend != "local":
        raise BenchError("--shared-planner needs --backend local (the parent must reach its workers)")
    job = TrialJob(cfg, out, save_observations, video, shared_planner, policy_object)
    if shared_planner:
        job.hold_policy(policy)
    tasks = [Task(s.id, s, tuple(k for k in range(cfg.poses) if (s.id, k) not in finished)) for s in specs]
    order = [(s.id, k) for s in specs for k in range(cfg.poses)]
    bar = progress_bar(len(order), len(order) - sum(len(t.units) for t in tasks), job.name, "trial", show_progress)
    t0 = time.perf_counter()
    try:
        stats = execute(job, tasks, execution, lambda task, unit, res: folder.append(res.record, res.extra), bar)
    finally:
        folder.close()
        bar.close()
    wall = time.perf_counter() - t0
    rows = folder.finalize(order)
    trials = [t for t in rows if "skipped" not in t]
    skipped = [{k: t[k] for k in ("object", "pose", "scene_seed", "detail")} for t in rows
               if t.get("skipped") == "unsettled"]
    rejected = {t["object"]: t["detail"] for t in rows if t.get("skipped") == "rejected"}
    header = {"metric_name": "Simulated grasp trials", "policy": cfg.policy, "policy_options": cfg.policy_options,
              "objects": cfg.objects,
              "robot": cfg.robot, "poses": cfg.poses, "seed": cfg.seed, "allow_mask": cfg.allow_mask,
              "config": config_doc, "versions": package_versions(), **folder.provenance(),
              "rejected": dict(sorted(rejected.items())), "unsettled_scenes": skipped}
    if callable(getattr(policy, "describe", None)):
        header["policy_info"] = policy.describe()
    summary = summarize(trials, header)
    write_summary(summary, out)
    write_tables(summary, out)
    write_timings(out, order, {"wall_s": round(wall, 2), "trials_run": stats.units, "retried": stats.retried,
                               "crashed": stats.crashed, "replaced_workers": stats.replaced_workers,
                               "execution": execution.describe(),
                               "shared_planner": asdict(job.planner_stats) if shared_planner else None})
    return summary


def write_timings(out: Path, order: list, this_run: dict) -> None:
    """timings.json: mean seconds per stage over the run's trials (timings.jsonl) and how
    this invocation ran. Kept apart from summary.json, which is a function of the config."""
    rank = set(order)
    rows = [r for r in read_trials(out / TIMINGS_FILE) if (r["object"], r["pose"]) in rank]
    doc = {"timing_means_s": timing_means(rows), "this_run": this_run}
    (out / TIMINGS_SUMMARY_FILE).write_text(json.dumps(doc, indent=2) + "\n")


def timing_means(trials: list[dict]) -> dict[str, float]:
    keys = sorted({k for t in trials for k in t.get("timings", {})})
    return {k: round(float(np.mean([t["timings"][k] for t in trials if k in t.get("timings", {})])), 5) for k in keys}


def graded_config(repeats: int, perturb: str, friction_grade: bool) -> GradedConfig | None:
    """--repeats, --perturb and --friction-grade as a GradedConfig (None: the one-shot trial)."""
    if perturb and repeats <= 1:
        raise BenchError("--perturb sizes the perturbations of --repeats K; give K >= 2")
    if repeats == 1 and not friction_grade:
        return None
    sizes = PerturbConfig()
    if perturb:
        try:
            values = [float(v) for v in perturb.split(",")]
        except ValueError:
            values = []
        if len(values) not in (3, 5):
            raise BenchError(f"--perturb {perturb!r}: expected POS_MM,ROT_DEG,FRICTION_FRAC[,OBJ_MM,OBJ_DEG]")
        names = ("gripper_mm", "gripper_deg", "friction_frac", "object_mm", "object_deg")
        sizes = replace(sizes, **dict(zip(names, values)))
    return GradedConfig(repeats=repeats, perturb=sizes, friction_grade=friction_grade)
