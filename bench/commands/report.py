"""`bench report RUN_DIR...`: report.md and a self-contained report.html (bench.report)."""

from __future__ import annotations

import argparse
from pathlib import Path


def main(args: argparse.Namespace) -> int:
    from bench.report import load_run, report_content, write_report
    from bench.results.clutter import is_clutter_run

    clutter = [is_clutter_run(Path(r)) for r in args.runs]
    if any(clutter):
        return _clutter_report(args, clutter)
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


def _clutter_report(args: argparse.Namespace, clutter: list[bool]) -> int:
    from bench.errors import BenchError
    from bench.report.clutter import write_clutter_report

    if not all(clutter):
        single = [r for r, c in zip(args.runs, clutter) if not c]
        raise BenchError(f"{', '.join(single)}: single-object runs; a report holds clutter runs or single-object runs, "
                         "not both")
    folders = [Path(r) for r in args.runs]
    out = Path(args.out) if args.out else (folders[0] / "report" if len(folders) == 1 else
                                           Path("results/reports") / "_vs_".join(f.name for f in folders))
    md, page = write_clutter_report(folders, out)
    print(f"wrote {md} and {page}")
    return 0
