"""`bench select POLICY RUN --data DATA`: pick a training run's snapshot by simulated success
on the data set's validation objects (policies.training.select)."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from bench.errors import BenchError


def main(args: argparse.Namespace) -> int:
    from bench.commands.common import execution_config
    from bench.policy import TRAINERS, import_factory, resolve_policy
    from policies.training.select import SelectConfig, select

    if args.policy not in TRAINERS:
        raise BenchError(f"no training task for '{args.policy}' (trainable: {', '.join(TRAINERS)})")
    cfg = SelectConfig(split=args.split, min_scenes=args.min_scenes, robot=args.robot, seed=args.seed)
    doc = select(args.policy, Path(args.run), Path(args.data), cfg, execution=execution_config(args))
    for label, r in doc["candidates"].items():
        print(f"{label}: {r['successes']}/{r['trials']}")
    print(f"chosen: {doc['chosen']} (epoch {doc['chosen_epoch']}); {doc['validation_objects']} validation objects x "
          f"{doc['poses']} poses; weights in {Path(args.run) / 'selected'}/")
    if "chosen_vs_final" in doc:
        print("against the final epoch: " + json.dumps(doc["chosen_vs_final"]))
    if args.install:
        target = Path(import_factory(args.policy, resolve_policy(args.policy)[0]).shipped)
        target.mkdir(parents=True, exist_ok=True)
        for f in (Path(args.run) / "selected").iterdir():
            shutil.copy2(f, target / f.name)
        print(f"installed the weights into {target}/")
    return 0
