"""The trial loop's own cost: the same trials' physics replayed alone against the compiled loop that ran them.

    python -m bench.measure.loop_overhead [--robot floating] [--limit 20] [--poses 2] [--repeats 2]

In one process, caches warm: a recording run gives the trials' mj_step calls (bench.measure.perf.replay, in C);
then the same trials run `repeats` times with the compiled loop, timing each `gb_run_steps` call (the steps,
the finger drive and the per-step checks, in C) and the whole run. A replay before and after the timed runs
says how far the machine's speed moved meanwhile. What the loop costs over the physics is its time against
the replay's; what the rest of a run costs (set-up, views, planning, records) is the wall against the loop.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import bench.sim.trial.state as trial_state
from bench.engine.benchmark import RunConfig, run_benchmark
from bench.execution import ExecConfig
from bench.measure.perf import recording, replay


class _TimedLibrary:
    """The compiled loop's library, with its `gb_run_steps` calls timed."""

    def __init__(self, lib, totals: list[float]) -> None:
        self._lib, self._totals = lib, totals

    def __getattr__(self, name: str):
        fn = getattr(self._lib, name)
        if name != "gb_run_steps":
            return fn

        def timed(*args):
            t0 = time.perf_counter()
            try:
                return fn(*args)
            finally:
                self._totals[0] += time.perf_counter() - t0
        return timed


def measure(robot: str, limit: int, poses: int, repeats: int) -> dict:
    cfg = RunConfig(policy="centroid", objects="ycb", poses=poses, limit=limit, robot=robot)
    original = trial_state.TrialState._run_compiled
    totals = [0.0]

    def run_compiled_timed(self, lib, *args, **kwargs):
        return original(self, _TimedLibrary(lib, totals), *args, **kwargs)

    with TemporaryDirectory() as tmp:
        with recording() as tape:  # also fills the caches the timed runs read
            run_benchmark(cfg, Path(tmp) / "rec", show_progress=False, save_observations=False)
        replays = [replay(tape)[0]]
        runs = []
        trial_state.TrialState._run_compiled = run_compiled_timed
        try:
            for k in range(repeats):
                totals[0] = 0.0
                t0 = time.perf_counter()
                run_benchmark(cfg, Path(tmp) / f"run{k}", show_progress=False, execution=ExecConfig(workers=0))
                runs.append({"wall_s": round(time.perf_counter() - t0, 2), "loop_s": round(totals[0], 2)})
        finally:
            trial_state.TrialState._run_compiled = original
        replays.append(replay(tape)[0])
    best = min(runs, key=lambda r: r["loop_s"])
    if best["loop_s"] == 0:  # no compiled loop here (no compiler): nothing to set against the replay
        return {"robot": robot, "limit": limit, "poses": poses, "replays_s": [round(r, 2) for r in replays],
                "runs": runs, "fastest_loop_vs_fastest_replay": None, "fastest_wall_vs_its_loop": None}
    return {"robot": robot, "limit": limit, "poses": poses, "replays_s": [round(r, 2) for r in replays],
            "runs": runs, "fastest_loop_vs_fastest_replay": round(best["loop_s"] / min(replays), 3),
            "fastest_wall_vs_its_loop": round(best["wall_s"] / best["loop_s"], 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="floating")
    parser.add_argument("--limit", type=int, default=20)
    parser.add_argument("--poses", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    print(json.dumps(measure(args.robot, args.limit, args.poses, args.repeats), indent=1))


if __name__ == "__main__":
    main()
