"""`bench` command line. Every user-facing error is one line on stderr and a non-zero exit."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

from bench.errors import BenchError


def _objects(args: argparse.Namespace) -> int:
    from bench.objects.asset import build_object
    from bench.objects.sets import resolve_set

    specs = resolve_set(args.set, unitless=args.unitless)
    if args.limit:
        specs = specs[: args.limit]
    rejected = 0
    print(f"{'id':40s} {'size (cm)':>20s} {'mass (g)':>9s} {'hulls':>5s}  status")
    for spec in specs:
        try:
            obj = build_object(spec)
        except BenchError as exc:
            rejected += 1
            print(f"{spec.id:40s} {'-':>20s} {'-':>9s} {'-':>5s}  rejected: {getattr(exc, 'problem', exc)}")
            continue
        size = "x".join(f"{e * 100:.1f}" for e in obj.extents)
        status = f"ok ({obj.decomposition}, {obj.decomposition_source})"
        if obj.repairs:
            status += "; repaired: " + "; ".join(obj.repairs)
        print(f"{spec.id:40s} {size:>20s} {obj.mass.mass * 1000:9.0f} {len(obj.hulls):5d}  {status}")
    print(f"{len(specs)} objects, {len(specs) - rejected} usable, {rejected} rejected", file=sys.stderr)
    return 0


def _scene(args: argparse.Namespace) -> int:
    from bench.scene_io import write_scene

    paths = write_scene(args.objects, args.object, args.seed, Path(args.out), unitless=args.unitless)
    for p in paths:
        print(p)
    return 0


def _assets(args: argparse.Namespace) -> int:
    from bench.objects.sets import resolve_set
    from bench.objects.ship import ship_decompositions

    specs = resolve_set(args.objects)
    if args.limit:
        specs = specs[: args.limit]
    results = ship_decompositions(specs, workers=args.workers)
    print(json.dumps(results, indent=1))
    return 0


def _trial(args: argparse.Namespace) -> int:
    from bench.single_trial import run_given_grasp

    jaw = args.jaw / 100 if args.jaw else None
    result = run_given_grasp(args.objects, args.object, args.seed, args.grasp, robot=args.robot, jaw_m=jaw,
                             frames=Path(args.frames) if args.frames else None)
    print(json.dumps(result, indent=2))
    return 0


def _run(args: argparse.Namespace) -> int:
    from bench.runner import RunConfig, run_benchmark

    from dataclasses import replace

    base = RunConfig().trial
    trial = replace(base, gripper=replace(base.gripper, jaw=args.jaw / 100))
    cfg = RunConfig(policy=args.policy, objects=args.objects, poses=args.poses, seed=args.seed, robot=args.robot,
                    limit=args.limit, allow_mask=args.allow_mask, trial=trial)
    out = Path(args.out or f"results/{args.policy.replace(':', '_').replace('.', '_')}_{args.objects.strip('/').replace('/', '_')}_{args.robot}")
    summary = run_benchmark(cfg, out)
    print((out / "per_object.md").read_text())
    lo, hi = summary["ci95"]
    print(f"{summary['policy']}: {summary['successes']}/{summary['trials']} = {100 * summary['success_rate']:.1f}% "
          f"(95% CI {100 * lo:.1f}-{100 * hi:.1f}%)  results in {out}/")
    return 0


def _dataset(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from bench.dataset.generate import DatasetConfig, generate

    base = DatasetConfig()
    cfg = DatasetConfig(objects=args.objects, scenes_per_object=args.scenes_per_object, seed=args.seed,
                        limit=args.limit, sampler=replace(base.sampler, candidates=args.candidates))
    result = generate(cfg, Path(args.out), workers=args.workers)
    print(json.dumps({k: v for k, v in result.items() if k not in ("config", "versions")}, indent=1))
    return 0


def _eval_rect(args: argparse.Namespace) -> int:
    from bench.eval_rect import RectEvalConfig, eval_rect

    cfg = RectEvalConfig(policy=args.policy, split=args.split, split_kind=args.split_kind,
                         allow_mask=args.allow_mask, simulate=args.sim, robot=args.robot)
    data = Path(args.data)
    out = Path(args.out or f"results/rect_{args.policy.replace(':', '_').replace('.', '_')}_{data.name}_{args.split}")
    summary = eval_rect(cfg, data, out)
    lo, hi = summary["ci95"]
    print((out / "per_object.md").read_text())
    print(f"rectangle metric: {summary['successes']}/{summary['trials']} = {100 * summary['success_rate']:.1f}% "
          f"(95% CI {100 * lo:.1f}-{100 * hi:.1f}%)")
    if summary["agreement_with_simulation"]:
        print("agreement with simulated trials:", json.dumps(summary["agreement_with_simulation"]))
    print(f"results in {out}/")
    return 0


def _add_set_args(p: argparse.ArgumentParser, positional: bool = False) -> None:
    if positional:
        p.add_argument("set", nargs="?", default="ycb", help="set name (ycb, random, shapes) or a folder of meshes")
    else:
        p.add_argument("--objects", default="ycb", help="set name (ycb, random, shapes) or a folder of meshes")
    p.add_argument("--unitless", action=argparse.BooleanOptionalAction, default=None,
                   help="rescale a folder's meshes with the unitless rule (default for folders) or trust metres")


COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], int], str]] = {
    "objects": (_objects, "list an object set: id, size, mass, hull count, status"),
    "scene": (_scene, "render one scene's observation in Jacquard's file naming"),
    "trial": (_trial, "run one given grasp (Jacquard line, pixels) in one scene and print the outcome"),
    "run": (_run, "benchmark a policy: every object in K poses, closed-loop trials, tables and CI"),
    "dataset": (_dataset, "generate a Jacquard-style dataset labelled by simulated trials"),
    "eval-rect": (_eval_rect, "rectangle metric (IoU > 25%, angle < 30 deg) on a dataset, with its agreement with trials"),
    "assets": (_assets, "decompose a set with CoACD into assets/ (what ships with the project)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench", description="graspbench: simulated grasp trials in MuJoCo")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("objects", help=COMMANDS["objects"][1])
    _add_set_args(p, positional=True)
    p.add_argument("--limit", type=int, default=0)
    p = sub.add_parser("scene", help=COMMANDS["scene"][1])
    _add_set_args(p)
    p.add_argument("--object", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p = sub.add_parser("trial", help=COMMANDS["trial"][1])
    p.add_argument("--objects", default="ycb")
    p.add_argument("--object", required=True)
    p.add_argument("--seed", type=int, default=0, help="scene seed (trials.jsonl's scene_seed)")
    p.add_argument("--grasp", required=True, help='"x;y;theta;opening;jaw" in pixels and degrees')
    p.add_argument("--robot", choices=["ur5", "floating"], default="ur5")
    p.add_argument("--jaw", type=float, default=0, help="finger width in cm (default: nearest to the line's jaw)")
    p.add_argument("--frames", default="", help="save a side view (PNG) after each phase into this folder")
    p = sub.add_parser("run", help=COMMANDS["run"][1])
    p.add_argument("--policy", default="centroid", help="registered name or package.module:Class")
    p.add_argument("--objects", default="ycb")
    p.add_argument("--poses", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--robot", choices=["ur5", "floating"], default="ur5")
    p.add_argument("--out", default="")
    p.add_argument("--limit", type=int, default=0, help="only the first N objects")
    p.add_argument("--allow-mask", action=argparse.BooleanOptionalAction, default=True,
                   help="give policies the object mask (Jacquard does); recorded with results")
    p.add_argument("--jaw", type=float, default=2.0, choices=[1.0, 2.0, 3.0, 4.0, 6.0],
                   help="finger width in cm (Jacquard's jaw sizes)")
    p = sub.add_parser("dataset", help=COMMANDS["dataset"][1])
    p.add_argument("--objects", default="random")
    p.add_argument("--scenes-per-object", type=int, default=2)
    p.add_argument("--out", required=True)
    p.add_argument("--limit", type=int, default=0, help="only the first N objects")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--candidates", type=int, default=100, help="grasp candidates per image")
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("eval-rect", help=COMMANDS["eval-rect"][1])
    p.add_argument("--policy", default="centroid")
    p.add_argument("--data", required=True, help="a dataset made by `bench dataset`, or a Jacquard folder")
    p.add_argument("--split", default="test", choices=["train", "val", "test", "all"])
    p.add_argument("--split-kind", default="object_wise", choices=["object_wise", "image_wise"])
    p.add_argument("--out", default="")
    p.add_argument("--robot", choices=["ur5", "floating"], default="floating")
    p.add_argument("--sim", action=argparse.BooleanOptionalAction, default=True,
                   help="also run each top grasp in its scene (generated data only)")
    p.add_argument("--allow-mask", action=argparse.BooleanOptionalAction, default=True)
    p = sub.add_parser("assets", help=COMMANDS["assets"][1])
    p.add_argument("--objects", default="ycb")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--limit", type=int, default=0)
    return parser


def _check_gl() -> str | None:
    """MuJoCo picks its GL backend when imported: a bad MUJOCO_GL or a missing library fails
    there, deep inside PyOpenGL. Import it here first to turn that into one clear line."""
    import os

    try:
        import mujoco  # noqa: F401
    except Exception as exc:
        return (f"cannot start MuJoCo with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} ({type(exc).__name__}: {exc}). "
                "Headless rendering needs MUJOCO_GL=egl (Debian: libegl1 libegl-mesa0) or MUJOCO_GL=osmesa "
                "(libosmesa6); unset MUJOCO_GL to let graspbench choose.").replace("\n", " ")
    return None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    problem = _check_gl()
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        return COMMANDS[args.command][0](args)
    except BenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
