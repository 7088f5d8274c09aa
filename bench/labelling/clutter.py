"""`bench dataset --scene pile|packed`: cluttered images labelled by simulated trials.

Per scene (the objects and settled poses of `bench run --scene KIND --seed S`'s scene K, from
bench.sim.clutter): render RGB-D and the mask of every object, sample candidates on the whole
mask (bench.labelling.sampler), and run each from the same settled scene with the labelling
trial (bench.labelling.generate.labelling_trial: floating gripper, from the pre-grasp pose, up to
the lift) among all the objects (bench.sim.trial.clutter): a candidate is positive when it
lifted and held an object. Every positive is retested with each of Jacquard's jaw sizes, as for
single objects. Files, per scene, in Jacquard's layout: `<kind>_<K>/0_<kind>_<K>_{RGB.png,
perfect_depth.tiff, mask.png, grasps.txt, candidates.jsonl}` plus `scenes.jsonl` (each scene's
objects and poses), `splits.json` and `dataset.json`.

The splits are by scene: a scene's objects recur in other scenes, so the object-wise split of a
clutter set keeps scenes, not objects, apart (dataset.json says so).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.cache import write_atomic
from bench.camera import metres_to_px, object_depth
from bench.data.splits import SPLITS_FILE, make_splits
from bench.errors import BenchError
from bench.execution import ExecConfig, RunFolder, Task, UnitResult, execute, progress_bar
from bench.grasp import Rectangle
from bench.labelling.generate import _rounded, first_jaw, labelling_trial, write_image
from bench.labelling.sampler import SamplerConfig, sample_candidates
from bench.objects.asset import build_object
from bench.objects.sets import resolve_set
from bench.provenance import package_versions
from bench.results.runs import SCENES_FILE, TIMINGS_FILE, is_crashed
from bench.sim.clutter import (
    ClutterConfig,
    clutter_model,
    clutter_scene_config,
    clutter_seed,
    settled_clutter_scene,
)
from bench.sim.robot.gripper import JAW_SIZES
from bench.sim.scene import SceneConfig, UnsettledScene
from bench.sim.stereo import StereoHead
from bench.sim.trial import TrialConfig
from bench.sim.trial.clutter import ClutterTrialEnv
from bench.execution.folder import config_doc as to_doc


@dataclass(frozen=True)
class ClutterDatasetConfig:
    objects: str = "ycb"
    units: str | None = None
    clutter: ClutterConfig = field(default_factory=ClutterConfig)
    scenes: int = 20
    seed: int = 0
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    scene: SceneConfig = field(default_factory=lambda: clutter_scene_config(SceneConfig()))  # the table's rolling resistance
    trial: TrialConfig = field(default_factory=labelling_trial)
    jaw_sizes: tuple[float, ...] = JAW_SIZES
    # --depth stereo: each image's depth as this head measures it, written as *_stereo_depth.tiff beside the
    # perfect one (labels come from the same trials either way); None: not in config.json, so sets made
    # without it are unchanged.
    stereo: StereoHead | None = None


def scene_name(cfg: ClutterDatasetConfig, index: int) -> str:
    return f"{cfg.clutter.kind}_{index:04d}"


def label_scene(cfg: ClutterDatasetConfig, index: int, specs: list, out: Path) -> dict:
    """Settle, render, sample, label and write one cluttered image; its scenes.jsonl record."""
    objs = [build_object(s) for s in specs]
    seed = clutter_seed(cfg.seed, index)
    model = clutter_model(objs, cfg.scene)
    walled = clutter_model(objs, cfg.scene, cfg.clutter) if cfg.clutter.kind == "pile" else None
    scene = settled_clutter_scene(objs, seed, cfg.scene, cfg.clutter, model, walled)
    base_jaw = cfg.trial.gripper.jaw
    envs: dict[float, ClutterTrialEnv] = {}

    def env_for(jaw: float) -> ClutterTrialEnv:
        if jaw not in envs:
            from dataclasses import replace

            trial = replace(cfg.trial, gripper=replace(cfg.trial.gripper, jaw=jaw))
            envs[jaw] = ClutterTrialEnv(objs, cfg.scene, trial, alone_model=model)
        return envs[jaw]

    env = env_for(first_jaw(cfg))
    env.reset(scene)
    obs = env.observe()
    rng = np.random.default_rng(seed + 7919)
    candidates = [_rounded(c) for c in sample_candidates(obs.depth, obs.mask, obs.K, rng, cfg.sampler)]
    obj_depth = object_depth(obs.depth, obs.mask)
    lines: list[str] = []
    rows: list[dict] = []
    for i, cand in enumerate(candidates):
        env.reset(scene)
        first = env.execute([cand], obs)
        held = [scene.ids[k] for k, h in enumerate(env.lift_heights) if h >= cfg.trial.min_lift]
        row = {"index": i, "grasp": cand.line(), "success": first.success, "reason": first.reason,
               "detail": first.detail, "jaw_m": base_jaw, "objects_lifted": held, "working_jaws_m": []}
        if first.success:
            for j in cfg.jaw_sizes:
                jenv = env_for(j)
                if jenv is not env:
                    jenv.reset(scene)
                ok = True if jenv is env else jenv.execute([cand], obs).success
                if ok:
                    row["working_jaws_m"].append(j)
                    jp = round(metres_to_px(j, obs.K, obj_depth), 2)
                    lines.append(Rectangle(cand.x, cand.y, cand.theta_deg, cand.opening, jp).line())
        rows.append(row)
    name = scene_name(cfg, index)
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    write_image(folder / f"0_{name}", obs, lines, rows)  # instance ids stay out: Jacquard's layout has one mask
    if cfg.stereo is not None:
        import cv2

        env.reset(scene)
        stereo = env.observe(cfg.stereo).depth
        write_atomic(folder / f"0_{name}_stereo_depth.tiff", lambda path: cv2.imwrite(str(path), stereo))
    return {"object": name, "folder": name, "image": f"0_{name}", "pose": 0, "scene": index, "scene_seed": seed,
            "objects": cfg.objects, "scene_objects": scene.ids, "object_poses": scene.poses(),
            "K": obs.K.tolist(), "cam_pose": obs.cam_pose.tolist(), "candidates": len(rows),
            "positives": sum(r["success"] for r in rows), "grasp_lines": len(lines)}


@dataclass
class ClutterLabelJob:
    cfg: ClutterDatasetConfig
    out: Path
    name: str = "label clutter"

    def setup(self) -> None:
        pass

    def open(self, task: Task):
        return task.payload

    def _skip(self, index: int, why: str, detail: str) -> UnitResult:
        name = scene_name(self.cfg, index)
        return UnitResult({"object": name, "pose": 0, "scene": index, "scene_seed": clutter_seed(self.cfg.seed, index),
                           "skipped": why, "detail": detail}, messages=[f"{why} {name}: {detail}"])

    def run(self, ctx, task: Task, unit) -> UnitResult:
        index, specs = ctx
        t0 = time.perf_counter()
        try:
            record = label_scene(self.cfg, index, specs, self.out)
        except UnsettledScene as exc:
            return self._skip(index, "unsettled", str(exc))
        except BenchError as exc:
            return self._skip(index, "rejected", str(getattr(exc, "problem", exc)))
        return UnitResult(record, {"seconds": round(time.perf_counter() - t0, 3)})

    def crashed(self, task: Task, unit, detail: str) -> UnitResult:
        return self._skip(task.payload[0], "crashed", detail)


def _identity(config: dict) -> dict:
    return {k: v for k, v in config.items() if k != "scenes"}  # --scenes only chooses which exist


def generate_clutter(cfg: ClutterDatasetConfig, out: Path, execution: ExecConfig | None = None,
                     show_progress: bool = True) -> dict:
    from bench.engine.clutter import clutter_pool, scene_units

    execution = execution or ExecConfig()
    pool, left_out, built = clutter_pool(resolve_set(cfg.objects, cfg.units), cfg.clutter)
    units = scene_units(cfg.seed, cfg.clutter, cfg.scenes, pool, built)
    out = Path(out).resolve()
    config_doc = {"kind": "clutter", **to_doc(cfg)}
    if cfg.stereo is None:
        del config_doc["stereo"]  # clutter sets made without it are unchanged
    folder = RunFolder(out, config_doc, _identity, records=SCENES_FILE, extras=TIMINGS_FILE)
    for stale in out.rglob("*.tmp.*") if out.is_dir() else ():
        stale.unlink()
    finished = folder.open()
    names = {u.index: scene_name(cfg, u.index) for u in units}
    tasks = [Task(names[u.index], (u.index, u.specs), (0,)) for u in units if (names[u.index], 0) not in finished]
    order = [(names[u.index], 0) for u in units]
    bar = progress_bar(len(order), len(order) - len(tasks), "label clutter", "img", show_progress)
    try:
        execute(ClutterLabelJob(cfg, out), tasks, execution, lambda t, u, res: folder.append(res.record, res.extra), bar)
    finally:
        folder.close()
        bar.close()
    rows = folder.finalize(order)
    records = [r for r in rows if "skipped" not in r]
    splits = make_splits([(r["object"], f"{r['folder']}/{r['image']}") for r in records], cfg.seed)
    write_atomic(out / SPLITS_FILE, lambda p: p.write_text(json.dumps(splits, indent=1) + "\n"))
    meta = {"config": config_doc, "seed": cfg.seed, "versions": package_versions(), **folder.provenance(),
            "splits": "by scene: a clutter set's object-wise split keeps scenes apart, not objects",
            "images": len(records), "candidates": sum(r["candidates"] for r in records),
            "positives": sum(r["positives"] for r in records), "grasp_lines": sum(r["grasp_lines"] for r in records),
            "skipped": {r["object"]: f"{r['skipped']}: {r['detail']}" for r in rows if "skipped" in r and not is_crashed(r)},
            "crashed": sum(is_crashed(r) for r in rows), "left_out_objects": left_out}
    write_atomic(out / "dataset.json", lambda p: p.write_text(json.dumps(meta, indent=1) + "\n"))
    return meta
