"""`bench dataset`: Jacquard-style images labelled by simulated trials.

Per scene (object, pose k): render RGB-D and mask, sample candidates (bench.dataset.sampler),
run each with the labelling trial (floating gripper, 2 cm jaw; shortened: it starts at the
pre-grasp pose and stops after the lift, see TrialConfig.start_at_pregrasp/stop_after_lift;
its agreement with the full trial is measured by `python -m bench.dataset.agreement`), and
retest every success with each of Jacquard's jaw sizes. Files, per image, in Jacquard's
layout: `<id>/<k>_<id>_{RGB.png, perfect_depth.tiff, mask.png, grasps.txt, candidates.jsonl}`
plus the top-level `scenes.jsonl` (everything `bench trial` needs to replay a label),
`splits.json` and `dataset.json` (config, seed, versions).

Each image is a pure function of (object, k, config, seed), so generation can stop anywhere:
files are written under temporary names and renamed, an image counts as done once its
line is in scenes.jsonl, and a rerun redoes only what is missing.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, as_completed
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from bench.dataset.sampler import SamplerConfig, sample_candidates
from bench.dataset.splits import make_splits
from bench.errors import BenchError
from bench.grasp import Rectangle
from bench.objects.asset import build_object
from bench.objects.sets import ObjectSpec, resolve_set
from bench.results import file_safe
from bench.provenance import git_commit, package_versions
from bench.results import read_trials
from bench.robot.gripper import JAW_SIZES
from bench.runner import scene_seed
from bench.scene import SceneConfig, build_scene_model, make_scene
from bench.trial import TrialConfig, TrialEnv


def labelling_trial() -> TrialConfig:
    """The benchmark's floating trial up to the lift, with the same timings: shorter
    timings or lifts changed outcomes (collision, slipped) on marginal grasps; the move and
    the drop are what is left out (half the simulated time)."""
    return TrialConfig(robot="floating", start_at_pregrasp=True, stop_after_lift=True)


@dataclass(frozen=True)
class DatasetConfig:
    objects: str = "random"
    units: str | None = None  # a folder's units or sizing profile (bench.objects.sets)
    scenes_per_object: int = 2
    seed: int = 0
    limit: int = 0
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    trial: TrialConfig = field(default_factory=labelling_trial)
    jaw_sizes: tuple[float, ...] = JAW_SIZES


def _write_atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp" + path.suffix)
    write(tmp)
    os.replace(tmp, path)


def _rounded(r: Rectangle) -> Rectangle:
    """Exactly what grasps.txt will hold, so that a label replays the simulated grasp."""
    return Rectangle.parse(r.line(), r.score)


def jaw_px(jaw_m: float, K: np.ndarray, depth: float) -> float:
    return round(jaw_m * K[0, 0] / depth, 2)


def label_image(spec: ObjectSpec, k: int, cfg: DatasetConfig, out: Path) -> dict:
    """Render, sample, label and write one image; returns its scenes.jsonl record."""
    obj = build_object(spec)
    _, scene_model = build_scene_model(obj, cfg.scene)
    seed = scene_seed(cfg.seed, spec.id, k)
    scene = make_scene(obj, seed, cfg.scene, scene_model)
    envs = {j: TrialEnv(obj, cfg.scene, replace(cfg.trial, gripper=replace(cfg.trial.gripper, jaw=j)))
            for j in cfg.jaw_sizes}
    base_jaw = cfg.trial.gripper.jaw
    env = envs[min(envs, key=lambda j: abs(j - base_jaw))]
    env.reset(scene)
    obs = env.observe()
    rng = np.random.default_rng(seed + 7919 * (k + 1))
    candidates = [_rounded(c) for c in sample_candidates(obs.depth, obs.mask, obs.K, rng, cfg.sampler)]
    obj_depth = float(np.median(obs.depth[obs.mask])) if obs.mask.any() else float(obs.depth.max())
    lines: list[str] = []
    rows: list[dict] = []
    for i, cand in enumerate(candidates):
        env.reset(scene)
        first = env.execute([cand], obs)
        row = {"index": i, "grasp": cand.line(), "success": first.success, "reason": first.reason,
               "detail": first.detail, "jaw_m": base_jaw, "working_jaws_m": []}
        if first.success:  # Jacquard's retest: every jaw size, a line per size that works
            for j, jenv in envs.items():
                ok = True if jenv is env else _retry(jenv, scene, obs, cand)
                if ok:
                    row["working_jaws_m"].append(j)
                    jp = jaw_px(j, obs.K, obj_depth)
                    lines.append(Rectangle(cand.x, cand.y, cand.theta_deg, cand.opening, jp).line())
        rows.append(row)

    safe = file_safe(spec.id)
    folder = out / safe
    folder.mkdir(parents=True, exist_ok=True)
    prefix = folder / f"{k}_{safe}"
    _write_atomic(Path(f"{prefix}_RGB.png"), lambda p: cv2.imwrite(str(p), cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2BGR)))
    _write_atomic(Path(f"{prefix}_perfect_depth.tiff"), lambda p: cv2.imwrite(str(p), obs.depth))
    _write_atomic(Path(f"{prefix}_mask.png"), lambda p: cv2.imwrite(str(p), obs.mask.astype(np.uint8) * 255))
    _write_atomic(Path(f"{prefix}_grasps.txt"), lambda p: p.write_text("".join(line + "\n" for line in lines)))
    _write_atomic(Path(f"{prefix}_candidates.jsonl"),
                  lambda p: p.write_text("".join(json.dumps(r) + "\n" for r in rows)))
    return {"object": spec.id, "folder": safe, "image": f"{k}_{safe}", "pose": k, "scene_seed": seed,
            "objects": cfg.objects, "K": obs.K.tolist(), "cam_pose": obs.cam_pose.tolist(),
            "object_pose": scene.pose_dict(), "candidates": len(rows),
            "positives": sum(r["success"] for r in rows), "grasp_lines": len(lines)}


def _retry(env: TrialEnv, scene, obs, cand: Rectangle) -> bool:
    env.reset(scene)
    return env.execute([cand], obs).success


def _task(args: tuple) -> tuple[dict | None, str | None, float]:
    spec, k, cfg, out = args
    t0 = time.perf_counter()
    try:
        return label_image(spec, k, cfg, out), None, time.perf_counter() - t0
    except BenchError as exc:
        return None, f"{spec.id}: {getattr(exc, 'problem', exc)}", time.perf_counter() - t0


def _identity(config: dict) -> dict:
    """What every image depends on; --limit and --scenes-per-object only choose which images
    exist, so a dataset can be extended in place."""
    return {k: v for k, v in config.items() if k not in ("limit", "scenes_per_object")}


def generate(cfg: DatasetConfig, out: Path, workers: int = 1, show_progress: bool = True) -> dict:
    specs = resolve_set(cfg.objects, cfg.units)
    if cfg.limit:
        specs = specs[: cfg.limit]
    out.mkdir(parents=True, exist_ok=True)
    config_doc = json.loads(json.dumps(asdict(cfg)))
    meta_path = out / "dataset.json"
    if meta_path.is_file() and _identity(json.loads(meta_path.read_text())["config"]) != _identity(config_doc):
        raise BenchError(f"{out}: holds a dataset made with another config; use a new --out")
    for stale in out.rglob("*.tmp.*"):
        stale.unlink()  # half-written files of an interrupted run
    scenes_path = out / "scenes.jsonl"
    done = read_trials(scenes_path)
    with scenes_path.open("w") as fh:
        fh.writelines(json.dumps(r) + "\n" for r in done)
    finished = {(r["object"], r["pose"]) for r in done}
    todo = [(s, k, cfg, out) for s in specs for k in range(cfg.scenes_per_object) if (s.id, k) not in finished]
    bar = tqdm(total=len(specs) * cfg.scenes_per_object, initial=len(finished), desc="label", unit="img",
               file=sys.stderr, disable=not show_progress)
    rejected: dict[str, str] = {}
    t0 = time.perf_counter()
    n_cand = 0
    work_s = 0.0
    with scenes_path.open("a") as fh:
        if workers > 1:
            # spawn: a forked child must not inherit the parent's GL context; an executor's
            # workers (unlike a Pool's) may start CoACD's own child process
            pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"))
            results = (f.result() for f in as_completed([pool.submit(_task, t) for t in todo]))
        else:
            pool, results = None, map(_task, todo)
        try:
            for record, error, seconds in results:
                work_s += seconds
                if error:
                    rejected[error.split(":")[0]] = error
                    tqdm.write(f"rejected {error}", file=sys.stderr)
                else:
                    fh.write(json.dumps(record) + "\n")
                    fh.flush()
                    n_cand += record["candidates"]
                    bar.set_postfix(cand_per_min=f"{60 * n_cand / max(time.perf_counter() - t0, 1e-9):.0f}")
                bar.update(1)
        finally:
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
    bar.close()
    wall = time.perf_counter() - t0
    records = sorted(read_trials(scenes_path), key=lambda r: (r["object"], r["pose"]))
    _write_atomic(scenes_path, lambda p: p.write_text("".join(json.dumps(r) + "\n" for r in records)))
    splits = make_splits([(r["object"], f"{r['folder']}/{r['image']}") for r in records], cfg.seed)
    _write_atomic(out / "splits.json", lambda p: p.write_text(json.dumps(splits, indent=1) + "\n"))
    meta = {"config": config_doc, "seed": cfg.seed, "versions": package_versions(), "git_commit": git_commit(),
            "images": len(records), "candidates": sum(r["candidates"] for r in records),
            "positives": sum(r["positives"] for r in records), "grasp_lines": sum(r["grasp_lines"] for r in records),
            "rejected": rejected}
    _write_atomic(meta_path, lambda p: p.write_text(json.dumps(meta, indent=1) + "\n"))
    stats = {"this_run": {"images": len(todo), "candidates": n_cand, "wall_s": round(wall, 1), "workers": workers,
                          "candidates_per_min": round(60 * n_cand / wall, 1) if wall > 0 else None,
                          "candidates_per_min_per_core": round(60 * n_cand / work_s, 1) if work_s > 0 else None}}
    (out / "generation_stats.json").write_text(json.dumps(stats, indent=1) + "\n")
    return {**meta, **stats}
