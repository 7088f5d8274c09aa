"""Read one run folder for a report: its trials, its summary (or, for a run that was cut
short, a summary built from the trials it has), its config and its saved observations."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bench.errors import BenchError
from bench.results.runs import OBSERVATIONS_DIR, TRIALS_FILE, VIDEOS_DIR, open_run, trial_stem
from bench.results.summary import summarize


@dataclass(frozen=True)
class RunFolder:
    path: Path
    trials: list[dict]
    summary: dict
    config: dict
    partial: bool  # no summary.json yet: an interrupted or running run

    @property
    def name(self) -> str:
        robot = self.summary.get("robot") or self.config.get("robot") or "?"
        return f"{self.summary.get('policy', '?')} on {self.summary.get('objects', '?')}, {robot}"

    def observation(self, trial: dict) -> Path | None:
        path = self.path / OBSERVATIONS_DIR / f"{trial_stem(str(trial['object']), trial['pose'])}.jpg"
        return path if path.is_file() else None

    def video(self, trial: dict) -> Path | None:
        path = self.path / VIDEOS_DIR / f"{trial_stem(str(trial['object']), trial['pose'])}.mp4"
        return path if path.is_file() else None


def load_run(folder: Path) -> RunFolder:
    run = open_run(folder)
    trials, config = run.trials, run.config
    if run.finished:
        summary, partial = run.summary, False
    else:
        header = {"metric_name": "Simulated grasp trials (partial run)", "policy": config.get("policy", "?"),
                  "objects": config.get("objects", "?"), "robot": config.get("robot"), "seed": config.get("seed"),
                  "config": config}
        summary, partial = summarize(trials, header), True
    trials_path = run.path / TRIALS_FILE
    if not trials:
        raise BenchError(f"{trials_path}: no trials yet")
    if any("pose" not in t or "scene_seed" not in t for t in trials):
        raise BenchError(f"{trials_path}: not the trials of a `bench run` (no pose/scene_seed; "
                         "`bench eval-rect` folders are summarised in their per_object.md)")
    return RunFolder(run.path, trials, summary, config, partial)
