"""Planning latency of a policy: `python -m bench.measure.plan_latency --policy ddnet` (`make perf-plan`).

Renders N observations (YCB objects in seeded poses, as `bench run` makes them), then times
`policy.plan(obs)` on each after a few warm-up calls, with torch and OpenCV limited to
`--threads` CPU threads. Reports the median, the 90th percentile and, for policies that
record them (`last_timing`), the network and grouping parts. Writes OUT/plan_<policy>.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import cv2
import numpy as np

from bench.errors import BenchError
from bench.objects.sets import resolve_set
from bench.policy import call_policy, load_policy, parse_policy_options
from bench.sim.object_sim import ObjectSim
from bench.sim.scene import SceneConfig, UnsettledScene, scene_seed
from bench.sim.trial import TrialConfig

WARMUP = 5


def observations(objects: str, n: int, seed: int = 0) -> list:
    specs = resolve_set(objects)
    obs, pose = [], 0
    while len(obs) < n:
        for spec in specs:
            sim = ObjectSim.open(spec, SceneConfig(), TrialConfig(robot="floating"))
            try:
                _, seen = sim.observe(scene_seed(seed, spec.id, pose))
            except UnsettledScene:
                continue
            obs.append(seen.for_policy(allow_mask=True))
            if len(obs) == n:
                break
        pose += 1
    return obs


def measure(policy_name: str, options: dict[str, str], n: int, threads: int, objects: str = "ycb") -> dict:
    cv2.setNumThreads(threads)
    policy = load_policy(policy_name, options)
    if "torch" in sys.modules:
        import torch

        torch.set_num_threads(threads)
    obs = observations(objects, n)
    for o in obs[:WARMUP]:
        call_policy(policy, o)
    times, parts = [], []
    for o in obs:
        plan = call_policy(policy, o)
        if plan.error:
            raise BenchError(f"policy '{policy_name}' failed to plan: {plan.error}")
        times.append(plan.seconds)
        if getattr(policy, "last_timing", None):
            parts.append(dict(policy.last_timing))
    ms = 1000 * np.array(times)
    result = {"policy": policy_name, "policy_options": options, "observations": n, "threads": threads,
              "image": list(obs[0].depth.shape), "median_ms": round(float(np.median(ms)), 2),
              "p90_ms": round(float(np.percentile(ms, 90)), 2), "mean_ms": round(float(ms.mean()), 2),
              "cpu": platform.processor() or platform.machine()}
    for key in sorted({k for p in parts for k in p}):
        result[f"median_{key.removesuffix('_s')}_ms"] = round(1000 * float(np.median([p[key] for p in parts])), 2)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="ddnet")
    parser.add_argument("--policy-opt", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--observations", type=int, default=200)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--objects", default="ycb")
    parser.add_argument("--out", default="results/perf", help="folder for plan_<policy>.json")
    parser.add_argument("--name", default="", help="the file's name (default plan_<policy>.json)")
    args = parser.parse_args()
    result = measure(args.policy, parse_policy_options(args.policy_opt), args.observations, args.threads, args.objects)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / (args.name or f"plan_{args.policy.replace(':', '_')}.json")).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
