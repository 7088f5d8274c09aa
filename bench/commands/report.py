"""`bench report RUN_DIR...`: report.md and a self-contained report.html (bench.report)."""

from __future__ import annotations

import argparse
from pathlib import Path


def main(args: argparse.Namespace) -> int:
    from bench.report import load_run, report_content, write_report

    runs = [load_run(Path(r)) for r in args.runs]
    if args.out:
        out = Path(args.out)
    elif len(runs) == 1:
        out = runs[0].path / "report"
    else:
        out = Path("results/reports") / "_vs_".join(r.path.name for r in runs)
    md, page = write_report(report_content(runs, with_trials=not args.no_trials), out)
    print(f"wrote {md} and {page}")
    return 0
