"""`make perf`: what a trial, a render and a benchmark run cost on this machine.

    python -m bench.perf [--objects ycb] [--limit 10]

Reports, per robot: physics steps per trial and physics ms per trial (the trial phases
only), render ms per observation (RGB + depth + mask), and end-to-end trials per minute of
the centroid policy (scene settling, rendering, planning and the trial), single process.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from bench.runner import RunConfig, run_benchmark


def measure(objects: str, limit: int, poses: int) -> dict:
    out = {}
    for robot in ("floating", "ur5"):
        with TemporaryDirectory() as tmp:
            cfg = RunConfig(policy="centroid", objects=objects, poses=poses, limit=limit, robot=robot)
            t0 = time.perf_counter()
            summary = run_benchmark(cfg, Path(tmp), show_progress=False)
            wall = time.perf_counter() - t0
            rows = [json.loads(line) for line in (Path(tmp) / "trials.jsonl").read_text().splitlines()]
            rows = [r for r in rows if "skipped" not in r]  # unsettled scenes were never trials
        phases = ("pregrasp", "approach", "close", "lift", "move", "release")
        full = [r for r in rows if all(p in r["timings"] for p in phases)]
        physics = [sum(r["timings"][p] for p in phases) for r in full]
        out[robot] = {
            "trials": summary["trials"],
            "success_rate": round(summary["success_rate"], 3),
            "physics_ms_per_full_trial": round(1000 * float(np.mean(physics)), 1) if physics else None,
            "render_ms": round(1000 * float(np.mean([r["timings"]["render"] for r in rows])), 1),
            "settle_ms": round(1000 * float(np.mean([r["timings"]["settle"] for r in rows])), 1),
            "end_to_end_trials_per_min": round(60 * summary["trials"] / wall, 0),
            "wall_s": round(wall, 1),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="ycb")
    parser.add_argument("--limit", type=int, default=20)
    parser.add_argument("--poses", type=int, default=3)
    args = parser.parse_args()
    result = measure(args.objects, args.limit, args.poses)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
