"""A `bench dataset` folder's scenes.jsonl: one record per labelled image (everything `bench
trial` needs to replay its labels), and a line per rejected or crashed scene."""

from __future__ import annotations

from pathlib import Path

from bench.results.runs import SCENES_FILE, read_trials


def image_records(folder: Path) -> list[dict]:
    """The labelled images of a data set (without the lines of rejected or crashed scenes)."""
    return read_trials(Path(folder) / SCENES_FILE, keep_skipped=False)


def is_generated(folder: Path) -> bool:
    """Whether `folder` was made by `bench dataset` (it has scenes.jsonl; a real Jacquard folder has not)."""
    return (Path(folder) / SCENES_FILE).is_file()
