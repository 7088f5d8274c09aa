"""`bench run`: every object of a set in K stable poses, one closed-loop trial each."""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from bench.errors import BenchError
from bench.grasp import Grasp
from bench.objects.asset import SimObject, build_object
from bench.objects.sets import ObjectSpec, resolve_set
from bench.observation import Observation
from bench.policy import PolicyInput, load_policy
from bench.provenance import git_commit, object_hash, package_versions
from bench.results import (OBSERVATIONS_DIR, VIDEOS_DIR, read_trials, summarize, trial_stem, write_summary,
                           write_tables)
from bench.scene import SceneConfig, UnsettledScene, build_scene_model, make_scene
from bench.trial import FAILURE_REASONS, TrialConfig, TrialEnv, TrialResult
from bench.video import VIDEO_MODES, TrialVideo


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
    scene: SceneConfig = field(default_factory=SceneConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)


def scene_seed(seed: int, object_id: str, pose: int) -> int:
    """A scene seed per (run seed, object, pose), stable across machines and set orderings."""
    digest = hashlib.sha256(f"{seed}|{object_id}|{pose}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def policy_input(obs, allow_mask: bool) -> PolicyInput:
    return PolicyInput(rgb=obs.rgb, depth=obs.depth, mask=obs.mask if allow_mask else None,
                       K=obs.K, cam_pose=obs.cam_pose)


def run_one(env: TrialEnv, scene, policy, seed: int, allow_mask: bool,
            on_observation: Callable[[Observation], None] | None = None) -> TrialResult:
    """Observe, plan and execute one trial; the policy's failures are recorded, not raised."""
    t0 = time.perf_counter()
    env.reset(scene)
    obs = env.observe()
    if on_observation is not None:
        on_observation(obs)
    t_render = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        if hasattr(policy, "reset"):
            policy.reset(seed)
        grasps: list[Grasp] = list(policy.plan(policy_input(obs, allow_mask)))
    except Exception as exc:  # a user's policy may raise anything
        return TrialResult(False, "policy_error", detail=f"{type(exc).__name__}: {exc}",
                           timings={"render": t_render, "plan": time.perf_counter() - t1})
    t_plan = time.perf_counter() - t1
    replan = (lambda wrist: list(policy.plan(policy_input(wrist, allow_mask)))) if env.cfg.replan_hz > 0 else None
    result = env.execute(grasps, obs, replan=replan)
    result.timings = {"render": round(t_render, 5), "plan": round(t_plan, 5), **result.timings}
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
    path = Path(folder) / "splits.json"
    if not sep or not path.is_file():
        raise BenchError(f"--split {split!r}: expected DATA_DIR:NAME with DATA_DIR/splits.json")
    try:
        wanted = set(json.loads(path.read_text())["object_wise"]["objects"][name])
    except (KeyError, json.JSONDecodeError):
        raise BenchError(f"{path}: has no object-wise split '{name}'") from None
    chosen = [s for s in specs if s.id in wanted]
    if not chosen:
        raise BenchError(f"{path}: none of the '{name}' objects is in this object set")
    return chosen


def _identity(config: dict) -> dict:
    """What every trial depends on; --limit and --poses only choose which trials exist, so a
    run can be extended in place."""
    return {k: v for k, v in config.items() if k not in ("limit", "poses", "split")}


def save_observation(obs: Observation, folder: Path, name: str) -> None:
    """The trial's observation as a JPEG (quality 90, ~20 KB at 320 px), for reports: they
    draw the executed grasp on it without the simulator. Output only; trials never read it."""
    folder.mkdir(exist_ok=True)
    cv2.imwrite(str(folder / f"{name}.jpg"), cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])


def run_benchmark(cfg: RunConfig, out: Path, show_progress: bool = True, save_observations: bool = True,
                  video: str = "none") -> dict:
    """Run (or resume) a benchmark into `out`; returns the summary. With save_observations,
    each trial's observation goes to out/observations/<object>_<pose>.jpg; with video
    "failures" or "all", a side-camera MP4 of those trials to out/videos/<object>_<pose>.mp4.
    Neither changes a trial (they only render), so neither is part of the run's config."""
    if video not in VIDEO_MODES:
        raise BenchError(f"--video must be one of {', '.join(VIDEO_MODES)}, got {video!r}")
    recorder = TrialVideo() if video != "none" else None
    if cfg.trial.robot != cfg.robot:
        cfg = replace(cfg, trial=replace(cfg.trial, robot=cfg.robot))
    specs = resolve_set(cfg.objects, cfg.units)
    if cfg.split:
        specs = objects_of_split(specs, cfg.split)
    if cfg.limit:
        specs = specs[: cfg.limit]
    policy = load_policy(cfg.policy, cfg.policy_options)
    out.mkdir(parents=True, exist_ok=True)
    config_doc = json.loads(json.dumps(asdict(cfg)))
    trials_path = out / "trials.jsonl"
    config_path = out / "config.json"
    obs_dir = out / OBSERVATIONS_DIR if save_observations else None
    done = read_trials(trials_path)
    if done and config_path.is_file() and _identity(json.loads(config_path.read_text())) != _identity(config_doc):
        raise BenchError(f"{out}: holds a run with another config; use a new --out")
    config_path.write_text(json.dumps(config_doc, indent=2) + "\n")
    # Resume: keep the complete lines, rewrite the file without a cut last line.
    with trials_path.open("w") as fh:
        for row in done:
            fh.write(json.dumps(row) + "\n")
    finished = {(r["object"], r["pose"]) for r in done}
    rejected: dict[str, str] = {}
    total = len(specs) * cfg.poses
    bar = tqdm(total=total, initial=len(finished), desc=f"{cfg.policy} on {cfg.objects}", unit="trial",
               file=sys.stderr, disable=not show_progress)
    with trials_path.open("a") as fh:
        for spec in specs:
            todo = [k for k in range(cfg.poses) if (spec.id, k) not in finished]
            if not todo:
                continue
            try:
                obj: SimObject = build_object(spec)
                asset = object_hash(obj)
                _, scene_model = build_scene_model(obj, cfg.scene)
                env = TrialEnv(obj, cfg.scene, cfg.trial)
                env.on_step = recorder
            except BenchError as exc:
                rejected[spec.id] = str(getattr(exc, "problem", exc))
                tqdm.write(f"rejected {spec.id}: {rejected[spec.id]}", file=sys.stderr)
                bar.update(len(todo))
                continue
            for k in todo:
                seed = scene_seed(cfg.seed, spec.id, k)
                t0 = time.perf_counter()
                try:
                    scene = make_scene(obj, seed, cfg.scene, scene_model)
                except UnsettledScene as exc:  # reported and skipped: never observed in motion
                    fh.write(json.dumps({"object": spec.id, "pose": k, "scene_seed": seed, "skipped": "unsettled",
                                         "detail": str(exc)}) + "\n")
                    fh.flush()
                    bar.update(1)
                    continue
                except BenchError as exc:
                    rejected[spec.id] = str(exc)
                    break
                t_settle = time.perf_counter() - t0
                name = trial_stem(spec.id, k)

                def on_observation(o: Observation, name: str = name) -> None:
                    if obs_dir is not None:
                        save_observation(o, obs_dir, name)
                    if recorder is not None:
                        recorder.start(env)

                result = run_one(env, scene, policy, seed, cfg.allow_mask, on_observation=on_observation)
                if recorder is not None and (video == "all" or not result.success):
                    recorder.write(out / VIDEOS_DIR / f"{name}.mp4")
                result.timings = {"settle": round(t_settle, 5), **result.timings}
                assert result.success or result.reason in FAILURE_REASONS
                fh.write(json.dumps(trial_record(cfg, spec, k, seed, scene, result, asset)) + "\n")
                fh.flush()
                bar.update(1)
    bar.close()
    selected = {(s.id, k) for s in specs for k in range(cfg.poses)}
    rows = [t for t in read_trials(trials_path) if (t["object"], t["pose"]) in selected]
    trials = [t for t in rows if "skipped" not in t]
    skipped = [{k: t[k] for k in ("object", "pose", "scene_seed", "detail")} for t in rows if "skipped" in t]
    header = {"metric_name": "Simulated grasp trials", "policy": cfg.policy, "policy_options": cfg.policy_options,
              "objects": cfg.objects,
              "robot": cfg.robot, "poses": cfg.poses, "seed": cfg.seed, "allow_mask": cfg.allow_mask,
              "config": config_doc, "versions": package_versions(), "git_commit": git_commit(),
              "rejected": rejected, "unsettled_scenes": skipped, "timing_means_s": timing_means(trials)}
    if callable(getattr(policy, "describe", None)):
        header["policy_info"] = policy.describe()
    summary = summarize(trials, header)
    write_summary(summary, out)
    write_tables(summary, out)
    return summary


def timing_means(trials: list[dict]) -> dict[str, float]:
    keys = sorted({k for t in trials for k in t.get("timings", {})})
    return {k: round(float(np.mean([t["timings"][k] for t in trials if k in t.get("timings", {})])), 5) for k in keys}
