"""`make perf`: the harness against its physics limit, on this machine, in one run.

    python -m bench.measure.perf [--limit 0] [--poses 5] [--memory-trials 5000] [--out results/baselines/perf]

Writes OUT/perf.json and OUT/perf.md (the README quotes the table). Measured:
- physics limit: the trial phases' own mj_step calls, recorded during a run and replayed
  alone (same models, same start states, same controls: the replay ends in the same states),
  as trials per minute on one core. The robot-free copy's steps (the pose a collision is
  judged against) are recorded but left out: the recording run stores those poses
  (bench.sim.alone_cache) and the timed runs read them, so they step none;
- end to end: `bench run` with `centroid` and 1 worker (observations saved, as by default),
  wall clock from start to summary (worker start-up included), and its ratio to the physics
  limit; the same with 2 workers, and the speed-up. These runs find the scenes, models and
  meshes cached by the run before them (as every run after a machine's first does); the
  first run on an empty cache is measured too;
- labelling: `bench dataset` candidates per minute with 1 worker (`make data`'s settings,
  caches filled as above), against the same labelling trials' physics alone;
- memory: each worker's resident memory over a long run (timings.jsonl records it per
  trial): the peak against the level after its first 5% of trials; the same work repeated
  (`--only memory-repeated`); and the largest object's footprint, RSS before, while and after
  it is open (`--only memory-footprint`): a rise that falls back is not growth;
- planning: the median latency of every shipped policy on one thread (as in a worker);
- graded: `bench run --repeats 3` against the one-shot run on the same scenes, 1 worker:
  trials per minute, and one repeat's cost as a share of a whole trial (`--only graded`
  re-measures just this part);
- clutter: `centroid-parts` on `--clutter-scenes` YCB piles of 5, 1 worker, caches warm: seconds per
  attempt and per cleared object (`--only clutter`);
- stereo: `bench run --depth stereo` against perfect depth on the same scenes (centroid, UR5, 1 worker,
  caches warm): trials per minute of each, their ratio, and the seconds one stereo observation adds
  (`--only stereo`). `--only short` re-measures the 40-trial rows alone.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from tempfile import TemporaryDirectory

import mujoco
import numpy as np

import bench.sim.trial.state
from bench.engine.benchmark import RunConfig, run_benchmark
from bench.execution import ExecConfig
from bench.labelling.generate import DatasetConfig, generate
from bench.objects.sets import resolve_set
from bench.provenance import git_commit
from bench.results.runs import TIMINGS_FILE, TRIALS_FILE, read_trials
from bench.sim.trial.graded import GradedConfig

SHIPPED = ("centroid", "random", "ddnet", "dexnet", "dexnet-analytic", "ggcnn", "grconvnet")
_PHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS
_START = mujoco.mjtState.mjSTATE_INTEGRATION | mujoco.mjtState.mjSTATE_WARMSTART


@dataclass
class _Segment:
    """Consecutive mj_step calls on one (model, data) with nothing else changing the state."""
    model: mujoco.MjModel
    start: np.ndarray
    timestep: float  # the model's step while recorded (a trial switches to the squeeze's step)
    ctrls: list = field(default_factory=list)
    ranges: list = field(default_factory=list)  # the finger drive's joint ranges (a ratchet) when they changed
    nsteps: list = field(default_factory=list)
    end: np.ndarray | None = None


class _Tape:
    """Stands in for the `mujoco` module inside bench.sim.trial: records every mj_step."""

    def __init__(self) -> None:
        self.segments: list[_Segment] = []
        self._last: tuple[int, int] | None = None
        self._range: np.ndarray | None = None

    def __getattr__(self, name: str):
        return getattr(mujoco, name)

    def _state(self, m: mujoco.MjModel, d: mujoco.MjData, sig: int) -> np.ndarray:
        out = np.empty(mujoco.mj_stateSize(m, sig))
        mujoco.mj_getState(m, d, out, sig)
        return out

    def mj_step(self, m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        seg = self.segments[-1] if self.segments else None
        if seg is None or self._last != (id(m), id(d)) or seg.timestep != m.opt.timestep or \
                not np.array_equal(self._state(m, d, _PHYSICS), seg.end):
            seg = _Segment(m, self._state(m, d, _START), float(m.opt.timestep))
            self.segments.append(seg)
            self._last = (id(m), id(d))
            self._range = None
        changed = self._range is None or not np.array_equal(self._range, m.jnt_range)
        self._range = m.jnt_range.copy() if changed else self._range
        seg.ranges.append(self._range if changed else None)
        seg.ctrls.append(d.ctrl.copy())
        seg.nsteps.append(nstep)
        mujoco.mj_step(m, d, nstep)
        seg.end = self._state(m, d, _PHYSICS)


@contextmanager
def environment(name: str, value: str) -> Iterator[None]:
    """The environment variable `name` set to `value` for this process and the workers it starts, then restored."""
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        yield
    finally:
        if old is None:
            del os.environ[name]
        else:
            os.environ[name] = old


@contextmanager
def recording() -> Iterator[_Tape]:
    tape = _Tape()
    bench.sim.trial.state.mujoco = tape  # where the trial steps (TrialState._run_python, _alone_pose)
    # The compiled loop calls mj_step from C, where no tape sees it: the recording run takes the
    # Python loop (the same steps, bench.sim.trial.compiled); the timed runs take the compiled one.
    try:
        with environment("GRASPBENCH_COMPILED_LOOP", "off"):
            yield tape
    finally:
        bench.sim.trial.state.mujoco = mujoco


def robot_free(seg: _Segment) -> bool:
    """A segment of the robot-free copy (the scene model: no actuators), not of a trial model."""
    return seg.model.nu == 0


def replay(tape: _Tape) -> tuple[float, float, int]:
    """Seconds to replay every trial segment (plain stepping), the fraction that ended in the
    recorded state, and the number of steps. The steps run in C (steploop.c's gb_replay: the
    controls, the joint ranges where they changed, mj_step), so the limit carries no Python per
    step; without the compiled library, in a Python loop (a limit a few percent lower). The
    robot-free copy's segments are left out (module docstring)."""
    from bench.sim.trial import compiled

    lib = compiled.library()
    datas: dict[int, mujoco.MjData] = {}
    exact, steps, seconds = 0, 0, 0.0
    end = np.empty(0)
    segments = [seg for seg in tape.segments if not robot_free(seg)]
    for seg in segments:
        d = datas.setdefault(id(seg.model), mujoco.MjData(seg.model))
        mujoco.mj_setState(seg.model, d, seg.start, _START)
        seg.model.opt.timestep = seg.timestep
        if lib is not None:
            ctrls = np.ascontiguousarray(np.array(seg.ctrls, dtype=np.float64).reshape(len(seg.ctrls), seg.model.nu))
            changed = [r for r in seg.ranges if r is not None]
            rows = np.ascontiguousarray(np.array(changed, dtype=np.float64).reshape(len(changed), -1)) \
                if changed else np.zeros((1, 2 * seg.model.njnt))
            range_of, k = [], 0
            for r in seg.ranges:
                range_of.append(k if r is not None else -1)
                k += r is not None
            range_of = compiled.int_array(range_of)
            nsteps = compiled.int_array(seg.nsteps)
            t0 = time.perf_counter()
            lib.gb_replay(seg.model._address, d._address, len(seg.ctrls), compiled.pointer(ctrls, compiled.c_double_p),
                          compiled.pointer(range_of, compiled.c_int_p), compiled.pointer(rows, compiled.c_double_p),
                          compiled.pointer(nsteps, compiled.c_int_p))
            seconds += time.perf_counter() - t0
        else:
            t0 = time.perf_counter()
            for ctrl, rng, n in zip(seg.ctrls, seg.ranges, seg.nsteps):
                d.ctrl[:] = ctrl
                if rng is not None:
                    seg.model.jnt_range[:] = rng
                mujoco.mj_step(seg.model, d, n)
            seconds += time.perf_counter() - t0
        steps += sum(seg.nsteps)
        end = np.empty(mujoco.mj_stateSize(seg.model, _PHYSICS))
        mujoco.mj_getState(seg.model, d, end, _PHYSICS)
        exact += bool(np.array_equal(end, seg.end))
    return seconds, exact / max(1, len(segments)), steps


def _trials(out: Path) -> int:
    return sum(1 for r in read_trials(out / TRIALS_FILE) if "skipped" not in r)


@contextmanager
def empty_cache() -> Iterator[None]:
    """An empty cache root (no settled scenes, compiled models or loaded meshes) for this
    process and its workers; the YCB decompositions ship in assets/, so CoACD never runs."""
    with TemporaryDirectory() as tmp, environment("GRASPBENCH_CACHE", tmp):
        yield


def benchmark_rates(robot: str, limit: int, poses: int) -> dict:
    """The physics limit and `bench run` against it. The machine's speed moves within minutes
    here (a replay of the same steps measured 162 and 301 trials/min in one `make perf`), so the
    limit is replayed again after each timed run and each run is set against the replays on
    either side of it; `limit_spread` says how far those replays differed."""
    cfg = RunConfig(policy="centroid", objects="ycb", poses=poses, limit=limit, robot=robot)
    with TemporaryDirectory() as tmp:
        with empty_cache():  # a first run on a machine: every scene settled, every model compiled
            t0 = time.perf_counter()
            run_benchmark(cfg, Path(tmp) / "cold", show_progress=False, execution=ExecConfig(workers=1))
            cold_wall = time.perf_counter() - t0
        # settling every scene (dropped, stepped to rest; with its look checks): physics that a first
        # run must do and the limit leaves out, so the first run's ratio cannot pass limit / (limit + this)
        cold_settle_s = sum(r["timings"].get("settle", 0.0) for r in read_trials(Path(tmp) / "cold" / TIMINGS_FILE))
        with recording() as tape:  # this run fills the caches the runs below use, as any earlier run would
            run_benchmark(cfg, Path(tmp) / "rec", show_progress=False, save_observations=False)
        n = _trials(Path(tmp) / "rec")
        physics_s, exact, steps = replay(tape)
        limits = [physics_s]  # seconds of each replay, one before and one after each timed run
        walls, files = {}, {}
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            run_benchmark(cfg, out, show_progress=False, execution=ExecConfig(workers=workers))
            walls[workers] = time.perf_counter() - t0
            files[workers] = (out / TRIALS_FILE).read_bytes()
            limits.append(replay(tape)[0])
        means = json.loads((Path(tmp) / "w1" / "timings.json").read_text())["timing_means_s"]
    around = {1: (limits[0] + limits[1]) / 2, 2: (limits[1] + limits[2]) / 2}  # the replays beside each run
    limit_rate = 60 * n / around[1]
    e2e = 60 * n / walls[1]
    return {"trials": n, "physics_steps_per_trial": round(steps / n), "replay_exact": round(exact, 4),
            "physics_limit_trials_per_min": round(limit_rate), "end_to_end_trials_per_min_1_worker": round(e2e),
            "end_to_end_vs_limit": round(e2e / limit_rate, 3),
            "limit_spread": round(max(limits) / min(limits) - 1, 3),
            "limit_replays_s": [round(x, 2) for x in limits],
            # the first run is set against the replay nearest it (after the recording run)
            "first_run_trials_per_min_1_worker": round(60 * n / cold_wall),
            "first_run_vs_limit": round(limits[0] / cold_wall, 3),
            "first_run_settle_s": round(cold_settle_s, 1),
            "first_run_ceiling": round(limits[0] / (limits[0] + cold_settle_s), 3),
            "end_to_end_trials_per_min_2_workers": round(60 * n / walls[2]),
            # each run's wall against the limit beside it: a machine that slowed between the two runs
            # does not read as a worse speed-up (the raw ratio of the walls is kept beside it)
            "speedup_1_to_2_workers": round((walls[1] / around[1]) / (walls[2] / around[2]), 2),
            "speedup_1_to_2_workers_raw": round(walls[1] / walls[2], 2),
            "same_files_1_and_2_workers": files[1] == files[2],
            "wall_s": {"first_run": round(cold_wall, 1), **{str(k): round(v, 1) for k, v in walls.items()}},
            "mean_ms_per_trial": {k: round(1000 * v, 1) for k, v in means.items()}}


def short_run_rates() -> dict:
    """A 40-trial run (the first 20 YCB objects x 2 poses: the size of the CI gate's subset), each
    robot, against its own physics limit: where start-up and per-object set-up weigh most."""
    out = {}
    for robot in ("floating", "ur5"):
        r = benchmark_rates(robot, 20, 2)
        out[robot] = {k: r[k] for k in ("trials", "physics_limit_trials_per_min", "end_to_end_vs_limit",
                                        "first_run_vs_limit", "first_run_settle_s", "first_run_ceiling",
                                        "limit_spread", "wall_s", "limit_replays_s")}
    out["git_commit"] = git_commit()
    return out


def graded_rates(limit: int, poses: int, repeats: int = 3) -> dict:
    """`bench run` centroid on the UR5, 1 worker, one-shot and with --repeats K (caches warm
    for both): trials (scenes) per minute, executions per minute, and what one repeat costs
    against a whole one-shot trial (settle, render and plan are paid once per scene)."""
    one = RunConfig(policy="centroid", objects="ycb", poses=poses, limit=limit, robot="ur5")
    graded = replace(one, graded=GradedConfig(repeats=repeats))
    with TemporaryDirectory() as tmp:
        run_benchmark(one, Path(tmp) / "warm", show_progress=False, save_observations=False)  # fills the caches
        walls = {}
        for name, cfg in (("one_shot", one), ("graded", graded)):
            t0 = time.perf_counter()
            run_benchmark(cfg, Path(tmp) / name, show_progress=False, execution=ExecConfig(workers=1))
            walls[name] = time.perf_counter() - t0
        n = _trials(Path(tmp) / "one_shot")
    per_trial = walls["one_shot"] / n
    per_repeat = (walls["graded"] - walls["one_shot"]) / (n * repeats)
    return {"repeats": repeats, "trials": n, "wall_s": {k: round(v, 1) for k, v in walls.items()},
            "one_shot_trials_per_min": round(60 * n / walls["one_shot"]),
            "graded_trials_per_min": round(60 * n / walls["graded"]),
            "graded_executions_per_min": round(60 * n * (repeats + 1) / walls["graded"]),
            "repeat_vs_one_shot_trial": round(per_repeat / per_trial, 3)}


def clutter_rates(scenes: int, objects_per_scene: int = 5) -> dict:
    """`bench run --policy centroid-parts --scene pile` on YCB with the UR5, 1 worker, caches warm
    (a first run fills them): seconds per scene, per attempt and per cleared object, and where a
    scene's time goes (settling the pile, the attempts)."""
    from bench.sim.clutter import ClutterConfig, clutter_scene_config
    from bench.sim.scene import SceneConfig

    cfg = RunConfig(policy="centroid-parts", objects="ycb", robot="ur5", scene=clutter_scene_config(SceneConfig()),
                    clutter=ClutterConfig(kind="pile", objects_per_scene=objects_per_scene), scenes=scenes)
    with TemporaryDirectory() as tmp:
        run_benchmark(cfg, Path(tmp) / "warm", show_progress=False, save_observations=False)
        t0 = time.perf_counter()
        summary = run_benchmark(cfg, Path(tmp) / "timed", show_progress=False, execution=ExecConfig(workers=1))
        wall = time.perf_counter() - t0
        rows = [json.loads(line) for line in (Path(tmp) / "timed" / "timings.jsonl").read_text().splitlines()]
    settle = sum(r["timings"].get("settle", 0.0) for r in rows)
    attempts = [a for r in rows for a in r["timings"].get("attempts", [])]
    return {"scenes": summary["scenes"], "objects_per_scene": objects_per_scene, "attempts": summary["attempts"],
            "cleared": summary["cleared"], "wall_s": round(wall, 1),
            "s_per_scene": round(wall / max(1, summary["scenes"]), 2),
            "s_per_attempt": round(wall / max(1, summary["attempts"]), 2),
            "s_per_cleared_object": round(wall / max(1, summary["cleared"]), 2),
            "settle_s_per_scene": round(settle / max(1, len(rows)), 2),
            "attempt_s_mean": round(sum(a["total"] for a in attempts) / max(1, len(attempts)), 2)}


def stereo_rates(limit: int, poses: int) -> dict:
    """`bench run --depth stereo` against perfect depth, centroid on the UR5, 1 worker, caches warm."""
    from bench.sim.stereo import STEREO_HEADS

    out = {}
    with TemporaryDirectory() as tmp:
        for depth, head in (("perfect", None), ("stereo", STEREO_HEADS["graspbench"])):
            cfg = RunConfig(policy="centroid", objects="ycb", robot="ur5", limit=limit, poses=poses, stereo=head)
            run_benchmark(cfg, Path(tmp) / f"warm_{depth}", show_progress=False, save_observations=False)
            t0 = time.perf_counter()
            summary = run_benchmark(cfg, Path(tmp) / depth, show_progress=False, execution=ExecConfig(workers=1))
            wall = time.perf_counter() - t0
            rows = [json.loads(line) for line in (Path(tmp) / depth / "timings.jsonl").read_text().splitlines()]
            out[depth] = {"trials": summary["trials"], "wall_s": round(wall, 1),
                          "trials_per_min": round(60 * summary["trials"] / wall, 1),
                          "render_s_mean": round(sum(r["timings"].get("render", 0.0) for r in rows) / max(1, len(rows)), 4)}
    out["slowdown"] = round(out["perfect"]["trials_per_min"] / out["stereo"]["trials_per_min"], 2)
    out["stereo_observation_extra_s"] = round(out["stereo"]["render_s_mean"] - out["perfect"]["render_s_mean"], 4)
    return out


def labelling_rates(limit: int, candidates: int) -> dict:
    """`make data`'s settings (random objects, 2 scenes each) on the first `limit` objects."""
    cfg = DatasetConfig(objects="random", scenes_per_object=2, limit=limit,
                        sampler=replace(DatasetConfig().sampler, candidates=candidates))
    with TemporaryDirectory() as tmp:
        with recording() as tape:
            meta = generate(cfg, Path(tmp) / "rec", show_progress=False)
        physics_s, exact, steps = replay(tape)
        t0 = time.perf_counter()
        generate(cfg, Path(tmp) / "w1", execution=ExecConfig(workers=1), show_progress=False)
        wall = time.perf_counter() - t0
    limit_rate = 60 * meta["candidates"] / physics_s
    rate = 60 * meta["candidates"] / wall
    return {"images": meta["images"], "candidates": meta["candidates"], "positives": meta["positives"],
            "replay_exact": round(exact, 4), "physics_limit_candidates_per_min": round(limit_rate),
            "candidates_per_min_1_worker": round(rate), "labelling_vs_limit": round(rate / limit_rate, 3),
            "wall_s": round(wall, 1)}


@contextmanager
def views_drawn() -> Iterator[None]:
    """Every view drawn (GRASPBENCH_VIEW_CACHE=off, for this process and the workers it starts), as
    a first run draws them: a worker then holds a GL context and each object's meshes uploaded to
    it, its largest footprint, and the measure does not depend on which views the cache holds."""
    with environment("GRASPBENCH_VIEW_CACHE", "off"):
        yield


def memory_growth(trials: int, workers: int) -> dict:
    with views_drawn():
        doc = _memory_growth(trials, workers)
        doc["repeated"] = repeated_growth(passes=math.ceil(trials / (5 * len(resolve_set("ycb")))))
    return {**doc, "views": "drawn", "same_39_objects_3_passes_rss_mb": object_churn(39, 3),
            "footprint": largest_object_footprint()}


def _memory_growth(trials: int, workers: int) -> dict:
    n_objects = len(resolve_set("ycb"))
    cfg = RunConfig(policy="centroid", objects="ycb", poses=math.ceil(trials / n_objects), robot="floating")
    with TemporaryDirectory() as tmp:
        # Every object's models compiled first (one pose each), as by any earlier run of the set: a
        # compile leaves its scratch in the heap until the worker trims it, which would make the
        # measure depend on what this machine ran before. The run's extra poses are settled here.
        run_benchmark(replace(cfg, poses=1), Path(tmp) / "warm", show_progress=False, save_observations=False,
                      execution=ExecConfig(workers=workers))
        t0 = time.perf_counter()
        run_benchmark(cfg, Path(tmp), show_progress=True, save_observations=False,
                      execution=ExecConfig(workers=workers))
        wall = time.perf_counter() - t0
        rows = read_trials(Path(tmp) / TIMINGS_FILE)
    by_worker: dict[int, list[tuple[int, float]]] = defaultdict(list)
    for r in rows:  # timings.jsonl is in canonical order: put each worker's back in its own order
        by_worker[r["worker_pid"]].append((r["worker_unit"], r["rss_mb"]))
    objects_of = {(r["worker_pid"], r["worker_unit"]): r["object"] for r in rows}
    per_worker = []
    for pid, series in by_worker.items():
        ordered = sorted(series)
        rss = [m for _, m in ordered]
        warm = rss[: max(1, len(rss) // 20)]
        half = len(rss) // 2
        # Within one object (its poses, models reused): a leak per trial would show here.
        spans: dict[str, list[float]] = defaultdict(list)
        for unit, m in ordered:
            spans[objects_of[(pid, unit)]].append(m)
        within = max(v[-1] - v[0] for v in spans.values())
        per_worker.append({"trials": len(rss), "objects": len(spans), "after_first_5pct_mb": max(warm),
                           "peak_mb": max(rss), "growth": round(max(rss) / max(warm) - 1, 4),
                           "peak_second_half_vs_first_half": round(max(rss[half:]) / max(rss[:half]) - 1, 4),
                           "largest_growth_within_an_object_mb": round(within, 1)})
    return {"trials": len(rows), "workers": len(per_worker), "wall_s": round(wall, 1), "per_worker": per_worker,
            "max_growth": max(w["growth"] for w in per_worker), "git_commit": git_commit()}


def _worker_core(poses: int, out: str):
    """A worker's own core (bench.execution.backends.WorkerCore: its allocator settings, its release
    between objects) for centroid on the floating gripper, `poses` poses an object."""
    from bench.engine.benchmark import TrialJob
    from bench.execution.backends import WorkerCore

    cfg = RunConfig(policy="centroid", objects="ycb", poses=poses, robot="floating")
    return WorkerCore(TrialJob(cfg, Path(out), save_observations=False), own_process=True)


def _run_object(core, spec, poses: int) -> None:
    """Every pose of one object through `core`, as a worker meets it."""
    from bench.execution import Task

    task = Task(spec.id, spec, tuple(range(poses)))
    for k in task.units:
        outcome = core.run(task, k)
        if outcome.kind != "ok":  # a measure of trials that did not run would measure nothing
            raise RuntimeError(f"{spec.id} pose {k}: {outcome.detail}")


def _repeated_trials(object_ids: list[str], poses: int, passes: int, out: str) -> list[float]:
    """In a fresh process, through a worker's own core: `passes` times over, every object of
    `object_ids` with the same `poses` trials each, as a worker meets objects. Its RSS after each
    pass: the same work again, so a rise from pass to pass is growth, not a larger object's footprint."""
    from bench.engine.benchmark import resident_mb

    specs = {s.id: s for s in resolve_set("ycb")}
    core = _worker_core(poses, out)
    rss = []
    for _ in range(passes):
        for oid in object_ids:
            _run_object(core, specs[oid], poses)
        rss.append(resident_mb())
    return rss


# The YCB object with the largest collision hull (16,931 vertices: CoACD keeps a sphere's every vertex,
# bench.objects.decompose), met between four of the set's first objects, as a worker meets objects.
LARGEST_OBJECT = "057_racquetball"
AROUND_LARGEST = ("003_cracker_box", "004_sugar_box", LARGEST_OBJECT, "005_tomato_soup_can", "006_mustard_bottle")


def _rss_after_each_object(object_ids: tuple[str, ...], poses: int, out: str, view_cache: str) -> list[float]:
    """In a fresh process, through a worker's own core: `poses` trials of each object in turn; RSS after each.
    `view_cache`: GRASPBENCH_VIEW_CACHE for this process ("off": every view drawn)."""
    from bench.engine.benchmark import resident_mb

    os.environ["GRASPBENCH_VIEW_CACHE"] = view_cache  # this process's own environment

    specs = {s.id: s for s in resolve_set("ycb")}
    core = _worker_core(poses, out)
    rss = []
    for oid in object_ids:
        _run_object(core, specs[oid], poses)
        rss.append(resident_mb())
    return rss


def largest_object_footprint(poses: int = 2) -> dict:
    """What the memory row's rise above a worker's first level is: the resident memory after the
    objects before the largest one, after it, and after the ones that follow, each in a fresh
    process. Once with every view drawn (GRASPBENCH_VIEW_CACHE=off: a GL context, each object's
    meshes uploaded to it, as on a first run), once with every view read from the cache (filled by
    a run between the two). Memory that falls back once the object is let go is its footprint
    while open, not growth."""
    import multiprocessing as mp

    at = AROUND_LARGEST.index(LARGEST_OBJECT)
    doc = {"objects": list(AROUND_LARGEST), "poses": poses, "largest": LARGEST_OBJECT}
    for name, setting in (("drawn", "off"), ("fill", "on"), ("cached", "on")):
        with TemporaryDirectory() as tmp, mp.get_context("spawn").Pool(1) as pool:
            rss = pool.apply(_rss_after_each_object, (AROUND_LARGEST, poses, tmp, setting))
        if name != "fill":
            doc[name] = {"rss_mb_after_each": [round(m, 1) for m in rss], "rise_mb": round(rss[at] - rss[at - 1], 1),
                         "after_next_mb": round(rss[at + 1] - rss[at - 1], 1)}
    return doc


def repeated_growth(passes: int, poses: int = 5, workers: int = 2) -> dict:
    """Memory over `passes` x (78 YCB objects x `poses`) trials, the objects split between
    `workers` processes as a run deals them (every other object): each worker's RSS after
    each pass, and its growth from the first pass's level to the largest after it."""
    import multiprocessing as mp


    ids = [s.id for s in resolve_set("ycb")]
    shares = [ids[w::workers] for w in range(workers)]
    with TemporaryDirectory() as tmp, mp.get_context("spawn").Pool(workers) as pool:
        # the first pass fills the caches (settled scenes, models) that the later passes read
        series = pool.starmap(_repeated_trials, [(share, poses, passes, tmp) for share in shares])
    return {"passes": passes, "trials": passes * poses * len(ids), "workers": workers,
            "rss_mb_after_each_pass": series,
            "growth_after_first_pass": max(round(max(r[1:]) / r[0] - 1, 4) for r in series)}


def _churn(n_objects: int, passes: int) -> list[float]:
    """In a fresh process: build, compile, settle and render the first n YCB objects, one
    after another and `passes` times over, as a worker meets objects; RSS after each pass."""
    import gc

    from bench.engine.benchmark import resident_mb
    from bench.execution.backends import release_memory
    from bench.sim.object_sim import ObjectSim
    from bench.sim.scene import SceneConfig, UnsettledScene, scene_seed
    from bench.sim.trial import TrialConfig

    cfg, out = SceneConfig(), []
    gc.freeze()  # as a worker process does after its set-up (WorkerCore)
    for _ in range(passes):
        for spec in resolve_set("ycb")[:n_objects]:
            sim = None  # the last object is let go before the next is built, as in a worker
            release_memory(collect=True)  # as a worker does between objects
            sim = ObjectSim.open(spec, cfg, TrialConfig(robot="floating"))
            for k in range(5):
                try:
                    sim.observe(scene_seed(0, spec.id, k))
                    break
                except UnsettledScene:
                    continue
        out.append(resident_mb())
    return out


def object_churn(n_objects: int = 39, passes: int = 3) -> list[float]:
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(1) as pool:
        return pool.apply(_churn, (n_objects, passes))


def planning_latency(n: int) -> dict:
    from bench.measure.plan_latency import measure

    return {p: measure(p, {}, n, threads=1)["median_ms"] for p in SHIPPED}


def markdown(doc: dict) -> str:
    b, lab, mem = doc["benchmark"], doc["labelling"], doc["memory"]
    rows = ["| measure | figure | target |", "|---|---|---|"]
    for robot, r in b.items():
        rows += [(f"| physics limit, {robot} (trial phases stepped alone, 1 core) | "
                 f"{r['physics_limit_trials_per_min']:,} trials/min | |"),
                 (f"| `bench run` centroid, {robot}, 1 worker | {r['end_to_end_trials_per_min_1_worker']:,} trials/min "
                 f"= **{100 * r['end_to_end_vs_limit']:.0f}%** of the limit | >= 85% |"),
                 (f"| the same, first run on a machine (empty cache) | "
                 f"{r['first_run_trials_per_min_1_worker']:,} trials/min = {100 * r['first_run_vs_limit']:.0f}% | |"),
                 (f"| the same, 2 workers | {r['end_to_end_trials_per_min_2_workers']:,} trials/min, "
                 f"**{r['speedup_1_to_2_workers']:.2f}x** (walls alone: {r['speedup_1_to_2_workers_raw']:.2f}x) | >= 1.8x |"),
                 (f"| the limit's replays beside the timed runs, {robot}: largest / smallest | "
                 f"{1 + r['limit_spread']:.2f} | |")]
    short = doc.get("short_run")
    if short:
        fl, ur = short["floating"], short["ur5"]
        rows += [(f"| a {fl['trials']}-trial run (20 YCB objects x 2 poses), 1 worker / its physics limit, floating / ur5 | "
                  f"**{100 * fl['end_to_end_vs_limit']:.0f}%** / **{100 * ur['end_to_end_vs_limit']:.0f}%** | >= 75% |"),
                 (f"| the same on an empty cache | {100 * fl['first_run_vs_limit']:.0f}% / "
                  f"{100 * ur['first_run_vs_limit']:.0f}% | >= 50% |")]
        if "first_run_ceiling" in fl:
            rows.append(f"| the same: settling its scenes (physics the limit leaves out), and the most the ratio could "
                        f"be with nothing else left, floating / ur5 | {fl['first_run_settle_s']:.1f} s, "
                        f"{100 * fl['first_run_ceiling']:.0f}% / {ur['first_run_settle_s']:.1f} s, "
                        f"{100 * ur['first_run_ceiling']:.0f}% | |")
    rows += [(f"| labelling, 1 worker | {lab['candidates_per_min_1_worker']:,} candidates/min = "
             f"**{100 * lab['labelling_vs_limit']:.0f}%** of its physics limit "
             f"({lab['physics_limit_candidates_per_min']:,}) | >= 70% |"),
             (f"| memory over {mem['trials']:,} trials, {mem['workers']} workers"
              + (", every view drawn" if mem.get("views") == "drawn" else "") + " | peak "
             f"{max(w['peak_mb'] for w in mem['per_worker']):.0f} MB per worker, growth "
             f"**{100 * mem['max_growth']:.1f}%** | < 10% |"),
             ("| the same: second half's peak vs the first half's; largest rise within one object's poses | "
             f"{100 * max(w['peak_second_half_vs_first_half'] for w in mem['per_worker']):+.1f}%; "
             f"{max(w['largest_growth_within_an_object_mb'] for w in mem['per_worker']):.1f} MB | |"),
             "| one process meeting the same 39 objects 3 times (built, compiled, settled, rendered): RSS after each "
             "pass | " + " / ".join(f"{m:.0f}" for m in mem["same_39_objects_3_passes_rss_mb"]) + " MB | |"]
    fp = mem.get("footprint")
    if fp:
        for name, how in (("drawn", "every view drawn"), ("cached", "every view read from the cache")):
            r = fp[name]
            rows.append(f"| the same: RSS of a fresh worker core after each of {', '.join(fp['objects'])} ({fp['poses']} "
                        f"trials each), {how} | " + " / ".join(f"{m:.0f}" for m in r["rss_mb_after_each"])
                        + f" MB: {r['rise_mb']:+.0f} MB while {fp['largest']} (the largest collision hull) is open, "
                          f"{r['after_next_mb']:+.0f} MB after the next | |")
    rep = mem.get("repeated")
    if rep:
        rows.append(f"| the same {rep['trials']:,} trials as {rep['passes']} passes over the 78 objects x 5 poses, "
                    f"{rep['workers']} workers: RSS after the first pass and the largest after it | "
                    + "; ".join(f"{r[0]:.0f} -> {max(r[1:]):.0f} MB" for r in rep["rss_mb_after_each_pass"])
                    + f", growth **{100 * rep['growth_after_first_pass']:.1f}%** | < 10% |")
    g = doc.get("graded")
    if g:
        rows.append(f"| `bench run --repeats {g['repeats']}` centroid, ur5, 1 worker ({g['trials']} scenes) | "
                    f"**{g['graded_trials_per_min']:,} trials/min** ({g['graded_executions_per_min']:,} executions/min; "
                    f"one-shot {g['one_shot_trials_per_min']:,}); a repeat costs "
                    f"{g['repeat_vs_one_shot_trial']:.2f} of a one-shot trial | |")
    c = doc.get("clutter")
    if c:
        rows.append(f"| clutter: `bench run --policy centroid-parts --scene pile`, ur5, 1 worker, {c['scenes']} piles of "
                    f"{c['objects_per_scene']} | **{c['s_per_attempt']:.1f} s per attempt**, "
                    f"**{c['s_per_cleared_object']:.1f} s per cleared object** ({c['s_per_scene']:.1f} s per scene, of "
                    f"which building the scene's models and its settled pile (cached) {c['settle_s_per_scene']:.1f} s; an "
                    f"attempt {c['attempt_s_mean']:.1f} s) | |")
    st = doc.get("stereo")
    if st:
        rows.append(f"| `bench run --depth stereo` centroid, ur5, 1 worker ({st['stereo']['trials']} trials) | "
                    f"**{st['stereo']['trials_per_min']:,} trials/min** against perfect depth's "
                    f"{st['perfect']['trials_per_min']:,}: **{st['slowdown']:.2f}x slower**; an observation costs "
                    f"{1000 * st['stereo']['render_s_mean']:.0f} ms against {1000 * st['perfect']['render_s_mean']:.0f} ms | |")
    rows.append("| planning, median, 1 thread | " + ", ".join(f"{p} {ms:.1f} ms" for p, ms in doc["planning_ms"].items())
                + " | |")
    return "\n".join(rows) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=0, help="YCB objects in the rate runs (0: all 78)")
    parser.add_argument("--poses", type=int, default=5)
    parser.add_argument("--label-objects", type=int, default=5)
    parser.add_argument("--candidates", type=int, default=48)
    parser.add_argument("--memory-trials", type=int, default=5000)
    parser.add_argument("--plan-observations", type=int, default=30)
    parser.add_argument("--out", default="results/baselines/perf")
    parser.add_argument("--clutter-scenes", type=int, default=10)
    parser.add_argument("--only", choices=["benchmark", "short", "memory", "memory-repeated", "memory-footprint", "graded",
                                           "clutter", "stereo"],
                        default=None, help="re-measure one part, keeping the others in OUT/perf.json "
                                           "(memory-repeated, memory-footprint: only that part of the memory rows)")
    args = parser.parse_args()
    out = Path(args.out)
    if args.only:
        doc = json.loads((out / "perf.json").read_text())
        if args.only == "benchmark":
            doc["benchmark"] = {robot: {**benchmark_rates(robot, args.limit, args.poses), "git_commit": git_commit()}
                                for robot in ("floating", "ur5")}
            doc["short_run"] = short_run_rates()
        elif args.only == "short":  # the 40-trial rows alone (a few minutes)
            doc["short_run"] = short_run_rates()
        elif args.only == "memory":
            doc["memory"] = memory_growth(args.memory_trials, workers=2)
        elif args.only == "memory-repeated":
            n_objects = len(resolve_set("ycb"))
            with views_drawn():
                doc["memory"]["repeated"] = {**repeated_growth(passes=math.ceil(args.memory_trials / (5 * n_objects))),
                                             "git_commit": git_commit()}
        elif args.only == "memory-footprint":
            doc["memory"]["footprint"] = {**largest_object_footprint(), "git_commit": git_commit()}
        elif args.only == "clutter":
            doc["clutter"] = clutter_rates(args.clutter_scenes)
        elif args.only == "stereo":
            doc["stereo"] = stereo_rates(args.limit or 20, 2 if not args.limit else args.poses)
        else:
            doc["graded"] = graded_rates(args.limit, args.poses)
        if args.only not in ("benchmark", "short", "memory-repeated", "memory-footprint"):
            doc[args.only]["git_commit"] = git_commit()
        (out / "perf.json").write_text(json.dumps(doc, indent=1) + "\n")
        (out / "perf.md").write_text(markdown(doc))
        print(markdown(doc))
        return
    doc = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                       "mujoco": mujoco.__version__}, "git_commit": git_commit(), "args": vars(args)}
    doc["benchmark"] = {robot: benchmark_rates(robot, args.limit, args.poses) for robot in ("floating", "ur5")}
    doc["short_run"] = short_run_rates()
    print(json.dumps({k: doc[k] for k in ("benchmark", "short_run")}, indent=1), flush=True)
    doc["labelling"] = labelling_rates(args.label_objects, args.candidates)
    print(json.dumps(doc["labelling"], indent=1), flush=True)
    doc["planning_ms"] = planning_latency(args.plan_observations)
    doc["graded"] = graded_rates(args.limit, args.poses)
    doc["clutter"] = clutter_rates(args.clutter_scenes)
    doc["stereo"] = stereo_rates(20, 2)
    doc["memory"] = memory_growth(args.memory_trials, workers=2)
    out.mkdir(parents=True, exist_ok=True)
    (out / "perf.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "perf.md").write_text(markdown(doc))
    print(markdown(doc))


if __name__ == "__main__":
    main()
