"""`bench gate RUN --baseline B`: the CI gate on success rate (bench.results.gate)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench.errors import BenchError


def main(args: argparse.Namespace) -> int:
    from bench.results.gate import format_verdict, gate, read_outcomes, write_baseline

    if args.write_baseline:
        doc = write_baseline(Path(args.run), Path(args.write_baseline))
        what = "scenes' first attempts" if doc["config"].get("clutter") else "trials"
        print(f"wrote {args.write_baseline}: `{doc['policy']}` {doc['successes']}/{doc['trials_count']} {what}")
        return 0
    if not args.baseline:
        raise BenchError("bench gate: give --baseline FILE (or --write-baseline FILE to make one)")
    run = read_outcomes(Path(args.run), allow_crashed=args.allow_crashed)
    base = read_outcomes(Path(args.baseline), allow_crashed=args.allow_crashed)
    verdict = gate(run, base, alpha=args.alpha)
    print(format_verdict(verdict, run, base))
    if args.json:
        Path(args.json).write_text(json.dumps(verdict.to_dict(), indent=1) + "\n")
    return 0 if verdict.passed else 1
