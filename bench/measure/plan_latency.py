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
import time
from pathlib import Path

import cv2
import numpy as np

from bench.objects.asset import build_object
from bench.objects.sets import resolve_set
from bench.policy import load_policy, parse_policy_options
from bench.commands.run import policy_input, scene_seed
from bench.sim.scene import SceneConfig, UnsettledScene, make_scene
from bench.sim.trial import TrialConfig, TrialEnv

WARMUP = 5


def observations(objects: str, n: int, seed: int = 0) -> list:
    specs = resolve_set(objects)
    obs, pose = [], 0
    while len(obs) < n:
        for spec in specs:
            obj = build_object(spec)
            try:
                scene = make_scene(obj, scene_seed(seed, spec.id, pose), SceneConfig())
            except UnsettledScene:
                continue
            env = TrialEnv(obj, SceneConfig(), TrialConfig(robot="floating"))
            env.reset(scene)
            obs.append(policy_input(env.observe(), allow_mask=True))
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
        policy.plan(o)
    times, parts = [], []
    for o in obs:
        t0 = time.perf_counter()
        policy.plan(o)
        times.append(time.perf_counter() - t0)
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
    args = parser.parse_args()
    result = measure(args.policy, parse_policy_options(args.policy_opt), args.observations, args.threads, args.objects)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"plan_{args.policy.replace(':', '_')}.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
