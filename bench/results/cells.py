"""The cells every generated table shares: a run folder's summary (or none), its rate with a 95% Wilson interval,
two runs of the same scenes paired, and the runs a `bench select --keep-runs` folder kept."""

from __future__ import annotations

import json
from pathlib import Path

from bench.errors import BenchError
from bench.results.compare import compare_runs
from bench.results.runs import SELECTION_FILE, SELECTION_FOLDERS, SUMMARY_FILE, format_rate, read_json
from bench.stats import wilson_interval


def summary_or_none(folder: Path) -> dict | None:
    path = folder / SUMMARY_FILE
    return read_json(path) if path.is_file() else None


def rate_cell(s: dict | None) -> str:
    """"k/n = r% (lo-hi)", or "-" without a run."""
    if s is None:
        return "-"
    return format_rate(s["successes"], s["trials"], wilson_interval(s["successes"], s["trials"]), label="")


DEPTH_OF_FOLDER = {folder: depth for depth, folder in SELECTION_FOLDERS.items()}


def kept_runs(folder: Path, label: str | None = None) -> dict[str, list[Path]]:
    """A --keep-runs folder's runs of the chosen weights (or of `label`'s), by depth."""
    path = folder / SELECTION_FILE
    if not path.is_file():
        return {}
    doc = json.loads(path.read_text())
    entry = doc.get(label) if label else doc["candidates"][doc["chosen"]]
    out: dict[str, list[Path]] = {}
    for rel in (entry or {}).get("runs", []):
        out.setdefault(DEPTH_OF_FOLDER[Path(rel).parts[0]], []).append(folder / rel)
    return out


def validation_cell(runs: list[Path]) -> str:
    """The pooled rate of several runs (a network's validation runs, both sets), or "-" when one is missing."""
    summaries = [summary_or_none(r) for r in runs]
    if not runs or any(s is None for s in summaries):
        return "-"
    return rate_cell({"successes": sum(s["successes"] for s in summaries), "trials": sum(s["trials"] for s in summaries)})


def validation_pair(runs: list[Path], shipped: list[Path]) -> str:
    """Scenes only `runs` grasp : scenes only `shipped` do, over validation runs paired by depth and set, and the
    exact McNemar p."""
    from bench.stats import mcnemar_exact

    def key(run: Path) -> tuple[str, str]:  # (depth folder, set): the same scenes
        return run.parent.parent.name, run.parent.name

    theirs = {key(r): r for r in shipped}
    pairs = [(r, theirs[key(r)]) for r in runs if key(r) in theirs]
    if not pairs or len(pairs) != len(runs):
        return "-"
    try:
        tables = [compare_runs(a, b)["table"] for a, b in pairs]
    except BenchError:
        return "not the same scenes"
    a, b = sum(t["a_only"] for t in tables), sum(t["b_only"] for t in tables)
    return f"{a}:{b}, p = {mcnemar_exact(a, b):.2g}"


def pair_cell(a: Path, b: Path) -> str:
    """A's rate minus B's on the same scenes, the exact McNemar p and the discordant scenes (A-only:B-only)."""
    if summary_or_none(a) is None or summary_or_none(b) is None:
        return "-"
    try:
        r = compare_runs(a, b)
    except BenchError:
        return "not the same scenes"
    return f"{100 * r['difference']:+.1f} pts, p = {r['p_value']:.2g} ({r['table']['a_only']}:{r['table']['b_only']})"
