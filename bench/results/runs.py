"""The one reader of a run folder: its file names, its records, and a rate as every table writes it.

A run folder (`bench run`, `bench eval-rect`; `bench dataset` writes the same kind of records
file, `scenes.jsonl`) holds `config.json`, a records file of JSON lines, `summary.json` once
the run has finished, `timings.jsonl`/`timings.json` (wall-clock, kept apart because they are
not a function of the config), `per_object.md`/`.csv`, and the observations and videos.

`read_trials()` is the one rule for records: only the last line can be cut (the parent writes
one flushed line at a time, and a resumed run rewrites the file without a cut line), so a cut
last line is dropped; a bad line anywhere else is a damaged file and an error, never a
silent truncation. `open_run()` gives compare, gate, report, tables and recheck one view of a
folder. This module imports no simulator.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from bench.errors import BenchError
from bench.protocol import CRASHED, FAILURE_REASONS  # noqa: F401  (read from here by the tables and tools)

CONFIG_FILE = "config.json"
TRIALS_FILE = "trials.jsonl"  # bench run, bench eval-rect
SCENES_FILE = "scenes.jsonl"  # bench dataset
SUMMARY_FILE = "summary.json"
TIMINGS_FILE = "timings.jsonl"
TIMINGS_SUMMARY_FILE = "timings.json"
PER_OBJECT_MD = "per_object.md"
PER_OBJECT_CSV = "per_object.csv"
OBSERVATIONS_DIR = "observations"  # <stem>.jpg: what the policy saw
VIDEOS_DIR = "videos"  # <stem>.mp4: with --video
# A `bench select` folder (bench.engine.selection): its record, each depth's validation runs' folder
# (RUN/<folder>/[SET/]LABEL), and the label of the shipped weights' runs (never a candidate)
SELECTION_FILE = "selection.json"
SELECTION_FOLDERS = {"perfect": "selection", "stereo": "selection-stereo"}
SHIPPED_LABEL = "shipped"


def file_safe(object_id: str) -> str:
    """Ids may hold slashes (paths in a folder set): make them one file-name component."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", object_id.replace("/", "__"))


def trial_stem(object_id: str, pose: int) -> str:
    """The file name (without extension) of one trial's outputs."""
    return f"{file_safe(object_id)}_{int(pose)}"


def is_crashed(record: dict) -> bool:
    """A harness fault, not a result: no count includes it, and a rerun of the same command retries it."""
    return record.get("reason") == CRASHED or record.get("skipped") == CRASHED


def read_json(path: Path) -> dict:
    """A result file's JSON; BenchError naming the file when it is not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError:
        raise BenchError(f"{path}: not valid JSON") from None


def read_trials(path: Path, keep_skipped: bool = True) -> list[dict]:
    """The records of a JSON-lines file ([] when there is none). A cut last line is
    dropped; a bad line elsewhere is a BenchError naming the file and the line. Without
    `keep_skipped`, the lines of units that were never trials (rejected objects, unsettled
    scenes) are left out; crashed units are kept either way (see summary.is_crashed)."""
    path = Path(path)
    if not path.is_file():
        return []
    lines = path.read_text().splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    rows = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1:
                break  # cut by an interruption
            raise BenchError(f"{path}: line {i + 1} is not JSON (a damaged file?)") from None
    return rows if keep_skipped else [r for r in rows if "skipped" not in r]


@dataclass(frozen=True)
class Run:
    """One run folder as its readers see it."""
    path: Path
    trials: list[dict]  # the records that are trials (crashed units included), in file order
    summary: dict  # summary.json, or {} while the run has none (interrupted, or still running)
    config: dict  # config.json, or {}

    @property
    def finished(self) -> bool:
        return bool(self.summary)

    @property
    def policy(self) -> str:
        """The policy's name, from the summary, the config or (every trial records it) a trial."""
        name = self.summary.get("policy") or self.config.get("policy")
        if not name and self.trials:
            name = self.trials[0].get("policy")
        return str(name or "?")


def open_run(folder: Path) -> Run:
    """A run folder with a trials.jsonl; BenchError when there is none."""
    folder = Path(folder)
    trials = folder / TRIALS_FILE
    if not trials.is_file():
        raise BenchError(f"{folder}: no {TRIALS_FILE} (not a `bench run` folder?)")
    summary = read_json(folder / SUMMARY_FILE) if (folder / SUMMARY_FILE).is_file() else {}
    config = read_json(folder / CONFIG_FILE) if (folder / CONFIG_FILE).is_file() else {}
    return Run(folder, read_trials(trials, keep_skipped=False), summary, config)


def format_rate(k: int, n: int, ci: tuple[float, float] | list[float], label: str = "95% Wilson CI") -> str:
    """"k/n = x% (95% Wilson CI lo-hi%)", or with label "" the compact "k/n = x% (lo-hi)"
    of the README's tables; `ci` is the interval as fractions."""
    lo, hi = ci
    rate = f"{k}/{n} = {100 * k / n if n else 0.0:.1f}%"
    if not label:
        return f"{rate} ({100 * lo:.1f}-{100 * hi:.1f})"
    return f"{rate} ({label} {100 * lo:.1f}-{100 * hi:.1f}%)"
