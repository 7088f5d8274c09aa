"""`bench difficulty`'s work: two measures per object of any set or folder of meshes, so that objects can be
graded the way the graded sets are.

- complexity: EGAD's shape measure (bench.objects.complexity), computed on the mesh alone;
- success_share: the share of sampled top-down antipodal candidates that succeed under graspbench's own
  trials, over several settled poses. The candidates and their trials are `bench dataset`'s (the labelling
  sampler with no uniform draws, the floating gripper, every candidate run from the same settled scene), so
  the labels land in OUT/labels as a data set and an interrupted run resumes. "Hard" means "few grasps hold
  under this judge"."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, replace
from pathlib import Path

from bench.errors import BenchError
from bench.execution import ExecConfig
from bench.results.runs import SCENES_FILE, read_trials

DIFFICULTY_FILE = "difficulty.csv"
COLUMNS = ("id", "complexity", "success_share", "successes", "candidates", "poses")


@dataclass(frozen=True)
class DifficultyConfig:
    objects: str = "ycb"
    units: str | None = None
    limit: int = 0
    poses: int = 3  # settled poses per object
    candidates: int = 24  # antipodal candidates per pose
    seed: int = 0


def measure_difficulty(cfg: DifficultyConfig, out: Path, execution: ExecConfig | None = None,
                       show_progress: bool = True) -> list[dict]:
    """Label every object's candidates (OUT/labels, resumable), measure its complexity, and write
    OUT/difficulty.csv; its rows, one per object (objects that could not be simulated have none: they
    are in OUT/labels/scenes.jsonl with why)."""
    from bench.labelling.generate import DatasetConfig, generate
    from bench.objects.asset import build_object
    from bench.objects.complexity import shape_complexity
    from bench.objects.sets import resolve_set

    if cfg.poses < 1 or cfg.candidates < 1:
        raise BenchError(f"--poses and --candidates must be at least 1, got {cfg.poses} and {cfg.candidates}")
    specs = resolve_set(cfg.objects, cfg.units)
    if cfg.limit:
        specs = specs[: cfg.limit]
    base = DatasetConfig()
    labels = Path(out) / "labels"
    generate(DatasetConfig(objects=cfg.objects, units=cfg.units, scenes_per_object=cfg.poses, seed=cfg.seed,
                           limit=cfg.limit, sampler=replace(base.sampler, candidates=cfg.candidates, uniform_fraction=0.0)),
             labels, execution=execution, show_progress=show_progress)
    by_object: dict[str, list[dict]] = {}
    for rec in read_trials(labels / SCENES_FILE, keep_skipped=False):
        by_object.setdefault(rec["object"], []).append(rec)
    rows = []
    for spec in specs:
        images = by_object.get(spec.id)
        if not images:
            continue  # rejected or never settled: the labels' scenes.jsonl says why
        tried = sum(int(r["candidates"]) for r in images)
        held = sum(int(r["positives"]) for r in images)
        rows.append({"id": spec.id, "complexity": round(shape_complexity(build_object(spec).mesh.to_trimesh(), spec.id), 4),
                     "success_share": round(held / tried, 4) if tried else 0.0, "successes": held,
                     "candidates": tried, "poses": len(images)})
    path = Path(out) / DIFFICULTY_FILE
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (Path(out) / "difficulty.json").write_text(json.dumps({"config": cfg.__dict__, "objects": rows}, indent=1) + "\n")
    return rows
