"""`bench compare RUN_A RUN_B`: the paired comparison of two runs of the same scenes (bench.results.compare)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(args: argparse.Namespace) -> int:
    from bench.results.compare import compare_runs, format_compare

    result = compare_runs(Path(args.run_a), Path(args.run_b), allow_partial=args.partial,
                          allow_crashed=args.allow_crashed)
    print(format_compare(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0
