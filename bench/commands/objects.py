"""`bench objects [SET]`: every object of a set, built as a trial builds it: size, mass, hulls, status."""

from __future__ import annotations

import argparse
import sys

from bench.errors import BenchError


def main(args: argparse.Namespace) -> int:
    from bench.objects.asset import build_object
    from bench.objects.sets import resolve_set

    specs = resolve_set(args.set, units=args.units)
    if args.limit:
        specs = specs[: args.limit]
    rejected = 0
    print(f"{'id':40s} {'size (cm)':>20s} {'mass (g)':>9s} {'mass from':>9s} {'hulls':>5s}  status")
    for spec in specs:
        try:
            obj = build_object(spec)
        except BenchError as exc:
            rejected += 1
            print(f"{spec.id:40s} {'-':>20s} {'-':>9s} {'-':>9s} {'-':>5s}  rejected: {getattr(exc, 'problem', exc)}")
            continue
        size = "x".join(f"{e * 100:.1f}" for e in obj.extents)
        status = f"ok ({obj.decomposition}, {obj.decomposition_source})"
        if obj.repairs:
            status += "; repaired: " + "; ".join(obj.repairs)
        print(f"{spec.id:40s} {size:>20s} {obj.mass.mass * 1000:9.0f} {obj.mass.source:>9s} {len(obj.hulls):5d}  {status}")
    print(f"{len(specs)} objects, {len(specs) - rejected} usable, {rejected} rejected", file=sys.stderr)
    return 0
