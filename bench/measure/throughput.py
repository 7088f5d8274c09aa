"""`make perf-dataset`: labelled candidates per minute, per core and on all cores.

    python -m bench.measure.throughput [--objects ycb] [--limit 6] [--candidates 64]

Generates the same small dataset twice into temporary folders, with 1 worker and with one
worker per core, and reports candidates per minute of wall time (the jaw-size retests of the
successes included: that is what a labelled candidate costs).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path
from tempfile import TemporaryDirectory

from bench.execution import ExecConfig
from bench.labelling.generate import DatasetConfig, generate


def measure(objects: str, limit: int, candidates: int) -> dict:
    cfg = DatasetConfig(objects=objects, scenes_per_object=1, limit=limit,
                        sampler=replace(DatasetConfig().sampler, candidates=candidates))
    out = {}
    for workers in sorted({1, os.cpu_count() or 1}):
        with TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            meta = generate(cfg, Path(tmp), execution=ExecConfig(workers=workers), show_progress=False)
            wall = time.perf_counter() - t0
        out[f"workers_{workers}"] = {"images": meta["images"], "candidates": meta["candidates"],
                                     "positives": meta["positives"], "wall_s": round(wall, 1),
                                     "candidates_per_min": round(60 * meta["candidates"] / wall)}
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", default="ycb")
    p.add_argument("--limit", type=int, default=6)
    p.add_argument("--candidates", type=int, default=64)
    a = p.parse_args()
    print(json.dumps(measure(a.objects, a.limit, a.candidates), indent=1))


if __name__ == "__main__":
    main()
