"""Re-make committed baselines' first objects with this code, each from its own config.json, and
check them trial by trial (bench.results.recheck); an eval-rect folder (no config.json) from the config its
summary.json records:
`python -m bench.measure.recheck_baselines FRESH_ROOT NAME... [--limit 4] [--baselines results/baselines]`."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from bench.engine.benchmark import RunConfig, run_benchmark
from bench.errors import BenchError
from bench.execution.folder import config_from_doc
from bench.results.recheck import recheck


def remake(name: str, fresh: Path, base: Path, limit: int) -> None:
    """Run baseline `name`'s config again on its first `limit` objects, into fresh/name: a `bench run`
    from its config.json, a `bench eval-rect` from the config its summary.json records."""
    if not (base / name / "config.json").is_file() and (base / name / "summary.json").is_file():
        return remake_rect(name, fresh, base, limit)
    cfg = config_from_doc(RunConfig, json.loads((base / name / "config.json").read_text()))
    run_benchmark(replace(cfg, limit=limit), fresh / name, show_progress=False, save_observations=False)


def remake_rect(name: str, fresh: Path, base: Path, limit: int) -> None:
    from bench.engine.rect_eval import RectEvalConfig, eval_rect

    summary = json.loads((base / name / "summary.json").read_text())
    if summary.get("metric_name") != "Rectangle metric":
        raise BenchError(f"{base / name}: no config.json, and its summary.json is not a bench eval-rect's")
    data = Path(summary["objects"])
    if not data.is_dir():  # recorded as the machine that made it had it: look for the set in ./data
        data = Path("data") / data.name
    if not data.is_dir():
        raise BenchError(f"{base / name}: its data set {summary['objects']} is not here (make data-restore)")
    cfg = config_from_doc(RectEvalConfig, summary["config"])
    eval_rect(replace(cfg, limit=limit), data, fresh / name, show_progress=False)


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.measure.recheck_baselines", description=__doc__.splitlines()[0])
    ap.add_argument("fresh_root")
    ap.add_argument("names", nargs="+", metavar="NAME", help="baseline folders under --baselines")
    ap.add_argument("--limit", type=int, default=4, help="objects per re-made baseline (default 4)")
    ap.add_argument("--baselines", default="results/baselines")
    args = ap.parse_args()
    fresh, base = Path(args.fresh_root), Path(args.baselines)
    for name in args.names:
        remake(name, fresh, base, args.limit)
        n, same, exact = recheck(fresh / name, base / name)
        print(f"{name}: {n} trials, same outcome {same}, same record {exact}", flush=True)


if __name__ == "__main__":
    main()
