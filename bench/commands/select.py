"""`bench select POLICY RUN --data DATA`: choose a training run's weights by simulated success
(bench.engine.selection), print the candidates, and optionally install the chosen ones."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench.engine.selection import BEATS_P, SelectConfig, keep_runs, select
from bench.errors import BenchError


def main(args: argparse.Namespace) -> int:
    from bench.arguments import execution_config
    from bench.policy import TRAINERS, import_factory, resolve_policy

    if args.policy not in TRAINERS:
        raise BenchError(f"no training task for '{args.policy}' (trainable: {', '.join(TRAINERS)})")
    cfg = SelectConfig(split=args.split, min_scenes=args.min_scenes, robot=args.robot, seed=args.seed, depth=args.depth,
                       from_epoch=args.from_epoch)
    data = [Path(d) for d in args.data]
    shipped = Path(import_factory(args.policy, resolve_policy(args.policy)[0]).shipped)
    against = shipped if (args.against_shipped or args.install) else None
    doc = select(args.policy, Path(args.run), data if len(data) > 1 else data[0], cfg, execution=execution_config(args),
                 against=against)
    for label, r in doc["candidates"].items():
        print(f"{label}: {r['successes']}/{r['trials']}")
    scenes = "; ".join(f"{v['data']}: {v['validation_objects']} validation objects x {v['poses']} poses"
                       + ("" if v.get("depth", "perfect") == "perfect" else f", {v['depth']} depth")
                       for v in doc["validation"])
    print(f"chosen: {doc['chosen']} (epoch {doc['chosen_epoch']}); {scenes}; weights in {Path(args.run) / 'selected'}/")
    if "chosen_vs_final" in doc:
        print("against the final epoch: " + json.dumps(doc["chosen_vs_final"]))
    if against is not None:
        vs, them = doc["chosen_vs_shipped"], doc["shipped"]
        print(f"the shipped weights: {them['successes']}/{them['trials']}; chosen-only:shipped-only "
              f"{vs['chosen_only']}:{vs['shipped_only']}, p = {vs['p_value']:.2g}"
              + ("" if len(vs["by_depth"]) < 2 else " (" + "; ".join(
                  f"{d}: {v['chosen_only']}:{v['shipped_only']}, p = {v['p_value']:.2g}"
                  for d, v in vs["by_depth"].items()) + ")"))
    if args.keep_runs:
        keep_runs(Path(args.run), doc, Path(args.keep_runs))
        print(f"the chosen weights' validation runs{' and the shipped ones' if against else ''} copied to {args.keep_runs}/")
    if args.install:
        from bench.storage import install_weights

        if not doc["chosen_vs_shipped"]["beats"] and not args.force:
            worse = doc["chosen_vs_shipped"]["loses_at"]
            raise BenchError(f"{args.run}: the chosen weights do not beat the shipped ones on the validation scenes "
                             f"(more scenes only they grasp, p < {BEATS_P}"
                             + (f"; they lose with {' and '.join(worse)} depth" if worse else "")
                             + f"); not installed (they are in "
                             f"{Path(args.run) / 'selected'}/; --force installs them anyway)")
        install_weights(Path(args.run) / "selected", shipped)
        print(f"installed the weights into {shipped}/")
    return 0
