"""`bench eval-rect`: the rectangle metric on a labelled data set (bench.engine.rect_eval), printed."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench.engine.rect_eval import RectEvalConfig, eval_rect
from bench.policy import parse_policy_options
from bench.results.runs import PER_OBJECT_MD, format_rate


def main(args: argparse.Namespace) -> int:
    """`bench eval-rect`: the parsed arguments as a RectEvalConfig, evaluated, and the table printed."""
    cfg = RectEvalConfig(policy=args.policy, policy_options=parse_policy_options(args.policy_opt), split=args.split, split_kind=args.split_kind,
                         allow_mask=args.allow_mask, simulate=args.sim, robot=args.robot, units=args.units,
                         friction=args.friction, physics=args.physics, jaw_in_iou=args.jaw_in_iou, camera=args.camera,
                         depth=args.depth, limit=args.limit)
    data = Path(args.data)
    out = Path(args.out or f"results/rect_{args.policy.replace(':', '_').replace('.', '_')}_{data.name}_{args.split}")
    summary = eval_rect(cfg, data, out)
    print((out / PER_OBJECT_MD).read_text())
    print(f"rectangle metric: {format_rate(summary['successes'], summary['trials'], summary['ci95'])}")
    if summary["agreement_with_simulation"]:
        print("agreement with simulated trials:", json.dumps(summary["agreement_with_simulation"]))
    print(f"results in {out}/")
    return 0
