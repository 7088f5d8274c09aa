"""A `bench dataset` folder's scenes.jsonl: one record per labelled image (everything `bench
trial` needs to replay its labels), and a line per rejected or crashed scene."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

from bench.camera import CameraConfig
from bench.errors import BenchError
from bench.results.runs import SCENES_FILE, read_trials
from bench.sim.physics import physics_from_record
from bench.sim.scene import SceneConfig


def image_records(folder: Path) -> list[dict]:
    """The labelled images of a data set (without the lines of rejected or crashed scenes)."""
    return read_trials(Path(folder) / SCENES_FILE, keep_skipped=False)


def is_generated(folder: Path) -> bool:
    """Whether `folder` was made by `bench dataset` (it has scenes.jsonl; a real Jacquard folder has not)."""
    return (Path(folder) / SCENES_FILE).is_file()


def scene_config_of(config: dict) -> SceneConfig:
    """The SceneConfig a data set's images were rendered and labelled with, from its recorded
    config (dataset.json's `config`); a field the record predates takes its default, its
    physics the value the code had then (bench.sim.physics.physics_from_record)."""
    record = config.get("scene", {})
    known = {f.name for f in fields(SceneConfig)}
    unknown = sorted(set(record) - known)
    if unknown:
        raise BenchError(f"a recorded scene config has fields this graspbench does not know: {', '.join(unknown)}")
    kwargs = {}
    for name, value in record.items():
        if name == "physics":
            kwargs[name] = physics_from_record(value)
        elif name == "camera":
            kwargs[name] = CameraConfig(**value)
        else:
            kwargs[name] = tuple(value) if isinstance(value, list) else value
    return SceneConfig(**kwargs)


def dataset_config(folder: Path) -> dict | None:
    """A `bench dataset` folder's recorded config (dataset.json), or None without one."""
    path = Path(folder) / "dataset.json"
    return json.loads(path.read_text()).get("config", {}) if path.is_file() else None
