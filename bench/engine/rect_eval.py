"""`bench eval-rect`: the rectangle metric on a labelled dataset, and, on the same scenes,
how often it agrees with a simulated trial.

A prediction is correct when the policy's top-ranked grasp has IoU > 25% and an angle
difference < 30 degrees with any ground-truth rectangle of the image (Cornell/Jacquard's
metric, bench.metrics.rect). Images without any ground-truth grasp are skipped and counted.
For data made by `bench dataset` (it has scenes.jsonl), the same top grasp is also executed
in its scene with the benchmark's trial (floating gripper by default, as the labels were
made), so the two metrics are measured on the same predictions.
For real Jacquard folders (no scenes.jsonl) intrinsics are unknown: policies get graspbench's
default camera intrinsics scaled to the image size, and no simulation is run.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from bench.camera import JAW_M, metres_to_px, table_depth, view_geometry
from bench.data.jacquard import iter_jacquard, read_depth, read_grasps_txt, read_mask, read_rgb
from bench.data.scenes import image_records, is_generated
from bench.data.splits import SPLITS_FILE, read_splits, split_members
from bench.errors import BenchError
from bench.grasp import as_rectangle
from bench.metrics.rect import rect_correct, rect_iou
from bench.objects.sets import find_object, resolve_set
from bench.policy import PolicyInput, call_policy, load_policy
from bench.provenance import git_commit, package_versions
from bench.results.runs import TRIALS_FILE
from bench.results.summary import summarize, write_summary, write_tables
from bench.sim.object_sim import ObjectSim
from bench.sim.robot.gripper import nearest_jaw_size
from bench.sim.scene import SceneConfig
from bench.sim.trial import TrialConfig


@dataclass(frozen=True)
class RectEvalConfig:
    policy: str = "centroid"
    policy_options: dict[str, str] = field(default_factory=dict)
    split: str = "test"  # train | val | test | all
    split_kind: str = "object_wise"  # object_wise | image_wise
    allow_mask: bool = True
    simulate: bool = True
    robot: str = "floating"
    iou_threshold: float = 0.25
    # How a prediction's jaw enters the IoU: "truth" gives each comparison the ground truth's
    # jaw (a policy is never asked to choose one: docs/policies.md), "policy" takes it as returned.
    jaw_in_iou: str = "truth"
    # The intrinsics a real Jacquard folder's images are given (bench.camera.CAMERAS, at the images' size):
    # Jacquard's own by default; generated datasets carry theirs.
    camera: str = "jacquard"
    angle_threshold_deg: float = 30.0
    units: str | None = None  # None: the units the dataset was made with
    friction: float | None = None  # None: the friction the dataset was made with
    physics: str | None = None  # a PHYSICS_PROFILES name; None: the physics the dataset was made with
    # which depth image the policy is given: perfect, or stereo (a data set made with `--depth stereo`; its
    # simulated trials then place the grasp on the same stereo depth, from the data set's recorded head)
    depth: str = "perfect"
    limit: int = 0  # only the first N objects' images (0: all): a quick subset, as `bench run --limit`


def _first_objects(samples, n: int):
    """The samples of the first n objects met (all when n is 0)."""
    seen: list[str] = []
    for sample in samples:
        obj = sample[1]["object"]
        if obj not in seen:
            seen.append(obj)
        if n and len(seen) > n:
            return
        yield sample


def _selected(data: Path, cfg: RectEvalConfig) -> set[str] | None:
    if cfg.split == "all":
        return None
    if not (data / SPLITS_FILE).is_file():
        raise BenchError(f"{data}: no {SPLITS_FILE} (use --split all for a folder without splits)")
    return split_members(read_splits(data), cfg.split_kind, "images", cfg.split, data / SPLITS_FILE)


def _generated_samples(data: Path, chosen: set[str] | None, depth: str = "perfect"):
    for rec in image_records(data):
        key = f"{rec['folder']}/{rec['image']}"
        if chosen is not None and key not in chosen:
            continue
        prefix = data / rec["folder"] / rec["image"]
        rgb = read_rgb(Path(f"{prefix}_RGB.png"))
        depth_image = read_depth(Path(f"{prefix}_{depth}_depth.tiff"), rgb.shape[:2])
        mask = read_mask(Path(f"{prefix}_mask.png"), rgb.shape[:2])
        truths = read_grasps_txt(f"{prefix}_grasps.txt")
        K = np.array(rec["K"])
        yield key, rec, PolicyInput(rgb, depth_image, mask, K, np.array(rec["cam_pose"]), view_geometry(K, depth_image)), truths


def _jacquard_samples(data: Path, camera: str = "jacquard", depth: str = "perfect"):
    """A real Jacquard folder's images, seen with the camera profile `camera` (bench.camera.CAMERAS:
    Jacquard's own by default) at the images' own size."""
    from dataclasses import replace as with_size

    from bench.camera import CAMERAS

    for s in iter_jacquard(data, depth=depth):
        h, w = s.rgb.shape[:2]
        cam = with_size(CAMERAS[camera], width=w, image_height=h)
        depth = s.depth if s.depth is not None else np.zeros((h, w), np.float32)
        yield (f"{s.object_id}/{s.image_id}", {"object": s.object_id},
               PolicyInput(s.rgb, depth, s.mask, cam.K, cam.pose, view_geometry(cam.K, depth)), s.grasps)


class _Simulator:
    """Runs a predicted grasp in its recorded scene; one model per object and jaw size."""

    def __init__(self, cfg: RectEvalConfig, data: Path) -> None:
        from bench.sim.physics import DEFAULT_PHYSICS, PHYSICS_PROFILES, physics_from_record

        made = json.loads((data / "dataset.json").read_text())["config"] if (data / "dataset.json").is_file() else {}
        self.units = cfg.units if cfg.units is not None else made.get("units")
        recorded = made.get("scene", {}).get("physics")
        if cfg.physics is None and recorded:  # the labels' own physics: their trials, re-run
            physics = physics_from_record(recorded)
        else:
            physics = PHYSICS_PROFILES[cfg.physics or DEFAULT_PHYSICS]
        self.cfg = cfg
        self.scene_cfg = SceneConfig(physics=physics.with_friction(cfg.friction))
        self.stereo = None
        if cfg.depth == "stereo":
            from bench.sim.stereo import StereoHead

            config = json.loads((data / "config.json").read_text()) if (data / "config.json").is_file() else {}
            if "stereo" not in config:
                raise BenchError(f"{data}: --depth stereo needs a data set made with `bench dataset --depth stereo` "
                                 "(its config.json records the head)")
            self.stereo = StereoHead(**config["stereo"])
        self._sims: dict[str, ObjectSim] = {}  # the last few objects' models (images come object by object)

    def run(self, rec: dict, rect, obs: PolicyInput) -> tuple[bool, str | None]:
        obj_key = rec["object"]
        scene_depth = float(np.median(obs.depth))
        jaw = nearest_jaw_size(rect.jaw, obs.K, scene_depth)
        if obj_key not in self._sims:
            if len(self._sims) >= 4:
                self._sims.pop(next(iter(self._sims)))
            spec = find_object(resolve_set(rec["objects"], self.units), obj_key)
            self._sims[obj_key] = ObjectSim.open(spec, self.scene_cfg, TrialConfig(robot=self.cfg.robot))
        sim = self._sims[obj_key]
        env = sim.env(jaw)
        env.reset(sim.scene(rec["scene_seed"]))
        result = env.execute([rect], env.observe(self.stereo, cached=True))
        return result.success, result.reason


def eval_rect(cfg: RectEvalConfig, data: Path, out: Path, show_progress: bool = True) -> dict:
    if not data.is_dir():
        raise BenchError(f"{data}: not a directory")
    generated = is_generated(data)
    chosen = _selected(data, cfg) if generated or cfg.split != "all" else None
    if cfg.depth not in ("perfect", "stereo"):
        raise BenchError(f"--depth must be perfect or stereo, not {cfg.depth!r}")
    samples = _generated_samples(data, chosen, cfg.depth) if generated else _jacquard_samples(data, cfg.camera, cfg.depth)
    samples = _first_objects(samples, cfg.limit)
    policy = load_policy(cfg.policy, cfg.policy_options)
    sim = _Simulator(cfg, data) if generated and cfg.simulate else None
    rows, skipped = [], 0
    for key, rec, obs, truths in tqdm(list(samples), desc=f"eval-rect {cfg.policy}", unit="img",
                                      file=sys.stderr, disable=not show_progress):
        if not truths:
            skipped += 1
            continue
        obs = obs.for_policy(cfg.allow_mask)
        plan = call_policy(policy, obs, seed=0)
        grasps = plan.grasps
        row = {"object": rec["object"], "image": key, "success": False, "reason": "no_grasp", "detail": plan.error}
        if grasps:
            jaw_px = metres_to_px(JAW_M, obs.K, table_depth(obs.depth))
            rect = as_rectangle(grasps[0], jaw_px)
            match = cfg.jaw_in_iou == "truth"
            ok = rect_correct(rect, truths, cfg.iou_threshold, cfg.angle_threshold_deg, match_jaw=match)
            row.update(success=ok, reason=None if ok else "no_match", grasp=rect.line(),
                       best_iou=round(max(rect_iou(replace(rect, jaw=t.jaw) if match else rect, t) for t in truths), 4))
            if sim is not None:
                row["sim_success"], row["sim_reason"] = sim.run(rec, rect, obs)
        rows.append(row)
    out.mkdir(parents=True, exist_ok=True)
    with (out / TRIALS_FILE).open("w") as fh:
        fh.writelines(json.dumps(r) + "\n" for r in rows)
    header = {"metric_name": "Rectangle metric", "policy": cfg.policy, "policy_options": cfg.policy_options, "objects": str(data), "split": cfg.split,
              "split_kind": cfg.split_kind, "allow_mask": cfg.allow_mask, "skipped_without_ground_truth": skipped,
              "agreement_with_simulation": agreement(rows) if sim is not None else None,
              "config": {k: v for k, v in cfg.__dict__.items() if (k, v) not in (("depth", "perfect"), ("limit", 0))}, "versions": package_versions(), "git_commit": git_commit()}
    if callable(getattr(policy, "describe", None)):
        header["policy_info"] = policy.describe()
    summary = summarize(rows, header)
    write_summary(summary, out)
    write_tables(summary, out)
    return summary


def agreement(rows: list[dict]) -> dict:
    sim_rows = [r for r in rows if "sim_success" in r]
    m = {"rect_correct_sim_success": 0, "rect_correct_sim_fail": 0, "rect_wrong_sim_success": 0, "rect_wrong_sim_fail": 0}
    for r in sim_rows:
        m[f"rect_{'correct' if r['success'] else 'wrong'}_sim_{'success' if r['sim_success'] else 'fail'}"] += 1
    n = len(sim_rows)
    sim_k = sum(r["sim_success"] for r in sim_rows)
    return {**m, "simulated": n, "sim_success_rate": round(sim_k / n, 4) if n else None,
            "agreement": round((m["rect_correct_sim_success"] + m["rect_wrong_sim_fail"]) / n, 4) if n else None}
