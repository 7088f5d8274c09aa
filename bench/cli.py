"""`bench` command line. Every user-facing error is one line on stderr and a non-zero exit."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

from bench.errors import BenchError
from bench.results.runs import format_rate
from bench.sim.robot import ROBOTS


def scene_config(args: argparse.Namespace):
    """The SceneConfig that --friction and --physics ask for (one place, for every verb)."""
    from dataclasses import replace

    from bench.sim.scene import PHYSICS_PROFILES, SceneConfig

    physics = replace(PHYSICS_PROFILES[args.physics], friction=args.friction)
    return SceneConfig(physics=physics)


def _objects(args: argparse.Namespace) -> int:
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


def _scene(args: argparse.Namespace) -> int:
    from bench.commands.scene import write_scene

    paths = write_scene(args.objects, args.object, args.seed, Path(args.out), units=args.units, cfg=scene_config(args))
    for p in paths:
        print(p)
    return 0


def _assets(args: argparse.Namespace) -> int:
    from bench.objects.sets import resolve_set
    from bench.objects.ship import ship_decompositions

    specs = resolve_set(args.objects)
    if args.limit:
        specs = specs[: args.limit]
    results = ship_decompositions(specs, execution=execution_config(args))
    print(json.dumps(results, indent=1))
    crashed = sum(status.startswith("crashed") for status in results.values())
    return crash_exit(crashed, len(results), "objects", 'the "crashed: ..." statuses above')


def _trial(args: argparse.Namespace) -> int:
    from bench.commands.trial import run_given_grasp

    jaw = args.jaw / 100 if args.jaw else None
    result = run_given_grasp(args.objects, args.object, args.seed, args.grasp, robot=args.robot, jaw_m=jaw,
                             scene_cfg=scene_config(args), units=args.units,
                             frames=Path(args.frames) if args.frames else None)
    print(json.dumps(result, indent=2))
    return 0


def _run(args: argparse.Namespace) -> int:
    from bench.commands.run import RunConfig, run_benchmark

    from dataclasses import replace

    base = RunConfig().trial
    trial = replace(base, gripper=replace(base.gripper, jaw=args.jaw / 100), replan_hz=args.replan_hz,
                    nudge=args.nudge)
    from bench.policy import parse_policy_options

    cfg = RunConfig(policy=args.policy, policy_options=parse_policy_options(args.policy_opt), objects=args.objects,
                    split=args.split or None, units=args.units, poses=args.poses, seed=args.seed,
                    robot=args.robot, limit=args.limit, allow_mask=args.allow_mask,
                    plan_time_limit_s=args.plan_time_limit, scene=scene_config(args), trial=trial)
    out = Path(args.out or f"results/{args.policy.replace(':', '_').replace('.', '_')}_{args.objects.strip('/').replace('/', '_')}_{args.robot}")
    summary = run_benchmark(cfg, out, save_observations=args.observations, video=args.video,
                            execution=execution_config(args), shared_planner=args.shared_planner)
    print((out / "per_object.md").read_text())
    print(f"{summary['policy']}: {format_rate(summary['successes'], summary['trials'], summary['ci95'])}  "
          f"results in {out}/")
    return crash_exit(summary["crashed"], summary["trials"] + summary["crashed"], "trials",
                      f'the "crashed" lines of {out / "trials.jsonl"}')


def _dataset(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from bench.labelling.generate import DatasetConfig, generate

    base = DatasetConfig()
    cfg = DatasetConfig(objects=args.objects, units=args.units, scenes_per_object=args.scenes_per_object,
                        seed=args.seed, limit=args.limit, sampler=replace(base.sampler, candidates=args.candidates),
                        scene=scene_config(args))
    result = generate(cfg, Path(args.out), execution=execution_config(args))
    print(json.dumps({k: v for k, v in result.items() if k not in ("config", "versions")}, indent=1))
    return crash_exit(result["crashed"], result["images"] + result["crashed"], "images",
                      f'the "crashed" lines of {Path(args.out) / "scenes.jsonl"}')


# The exit status of a run that finished but had units the harness failed (2: a BenchError).
EXIT_CRASHED = 3


def crash_exit(crashed: int, units: int, what: str, causes: str) -> int:
    """0, or EXIT_CRASHED with one line naming how many units crashed and where the causes are."""
    if not crashed:
        return 0
    print(f"error: {crashed} of {units} {what} crashed (harness faults, left out of every count above); "
          f"the causes are {causes}; run the same command again to retry them",
          file=sys.stderr)
    return EXIT_CRASHED


def _eval_rect(args: argparse.Namespace) -> int:
    from bench.commands.eval_rect import RectEvalConfig, eval_rect

    from bench.policy import parse_policy_options

    cfg = RectEvalConfig(policy=args.policy, policy_options=parse_policy_options(args.policy_opt), split=args.split, split_kind=args.split_kind,
                         allow_mask=args.allow_mask, simulate=args.sim, robot=args.robot, units=args.units,
                         friction=args.friction, physics=args.physics)
    data = Path(args.data)
    out = Path(args.out or f"results/rect_{args.policy.replace(':', '_').replace('.', '_')}_{data.name}_{args.split}")
    summary = eval_rect(cfg, data, out)
    print((out / "per_object.md").read_text())
    print(f"rectangle metric: {format_rate(summary['successes'], summary['trials'], summary['ci95'])}")
    if summary["agreement_with_simulation"]:
        print("agreement with simulated trials:", json.dumps(summary["agreement_with_simulation"]))
    print(f"results in {out}/")
    return 0


def _train(args: argparse.Namespace) -> int:
    import shutil

    from bench.policy import TRAINERS, import_factory, parse_policy_options

    if args.policy not in TRAINERS:
        raise BenchError(f"no training task for '{args.policy}' (trainable: {', '.join(TRAINERS)})")
    make_task = import_factory(args.policy, TRAINERS[args.policy])
    try:
        task = make_task(parse_policy_options(args.model_opt))
    except ValueError as exc:
        raise BenchError(f"bench train {args.policy}: {exc}") from None
    from policies.training.loop import TrainConfig, train

    cfg = TrainConfig(epochs=args.epochs, seed=args.seed, device=args.device, threads=args.threads,
                      batch_size=args.batch_size, export=args.export)
    out = Path(args.out or f"results/train/{args.policy}")
    record = train(task, Path(args.data), out, cfg, resume=args.resume)
    print(json.dumps({k: record[k] for k in ("epochs", "exported_epoch", "final_validation", "best_validation",
                                             "wall_time_s")}, indent=1))
    if args.install:
        from bench.policy import resolve_policy

        target = Path(import_factory(args.policy, resolve_policy(args.policy)[0]).shipped)
        target.mkdir(parents=True, exist_ok=True)
        for f in (out / "weights").iterdir():
            shutil.copy2(f, target / f.name)
        print(f"installed the weights into {target}/")
    print(f"weights in {out / 'weights'}/ (checkpoint: {out / 'checkpoint.pt'})")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from bench.results.compare import compare_runs, format_compare

    result = compare_runs(Path(args.run_a), Path(args.run_b), allow_partial=args.partial,
                          allow_crashed=args.allow_crashed)
    print(format_compare(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0


def _gate(args: argparse.Namespace) -> int:
    from bench.results.gate import format_verdict, gate, read_outcomes, write_baseline

    if args.write_baseline:
        doc = write_baseline(Path(args.run), Path(args.write_baseline))
        print(f"wrote {args.write_baseline}: `{doc['policy']}` {doc['successes']}/{doc['trials_count']} trials")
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


def _report(args: argparse.Namespace) -> int:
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


def _add_units(p: argparse.ArgumentParser) -> None:
    from bench.objects.units import UNIT_CHOICES

    p.add_argument("--units", default=None, choices=UNIT_CHOICES,
                   help="a folder's units (m, cm, mm, in keep its size) or sizing profile (jacquard: longest side "
                        "8-90 cm, the default for folders; graspable: 8-30 cm); default: the folder's graspbench.toml")


def _add_execution(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: one per core); 0: in this process, unprotected. "
                        "The files are the same for any number")
    p.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="local processes, or Ray actors (pip install 'graspbench[ray]'; see README, Clusters)")
    p.add_argument("--address", default=None, help="with --backend ray: a running Ray cluster (default: start one here)")
    p.add_argument("--unit-time-limit", type=float, default=900.0, metavar="S",
                   help="a worker with no result for this long (one trial, one image) is hung: it is replaced "
                        "and the unit retried once, then recorded as crashed")


def execution_config(args: argparse.Namespace):
    from bench.execution import ExecConfig

    return ExecConfig(workers=args.workers, backend=args.backend, address=args.address,
                      unit_time_limit_s=args.unit_time_limit)


def _add_allow_crashed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-crashed", action="store_true",
                   help="accept runs with crashed units (harness faults), leaving their scenes out of both sides; "
                        "without it such a run is refused")


def _add_policy_opt(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy-opt", action="append", default=[], metavar="KEY=VALUE",
                   help="a policy option (repeatable), e.g. weights=PATH or centre_matching=false; recorded in summary.json")


def add_physics_arguments(p: argparse.ArgumentParser) -> None:
    """--units, --friction and --physics, for scripts (bench.measure.agreement) that simulate too."""
    _add_units(p)
    _add_physics(p)


def _add_physics(p: argparse.ArgumentParser, friction_default: float | None = 0.25) -> None:
    p.add_argument("--friction", type=float, default=friction_default,
                   help="sliding friction of every contact pair (default 0.25: pybullet's 0.5 x 0.5, as in Jacquard)")
    p.add_argument("--physics", default="anti-slip", choices=["anti-slip", "mujoco-defaults"],
                   help="contact solver settings: elliptic cones, impratio 10, noslip (default) or MuJoCo's defaults")


def _add_set_args(p: argparse.ArgumentParser, positional: bool = False) -> None:
    if positional:
        p.add_argument("set", nargs="?", default="ycb", help="set name (ycb, random, shapes) or a folder of meshes")
    else:
        p.add_argument("--objects", default="ycb", help="set name (ycb, random, shapes) or a folder of meshes")
    _add_units(p)


COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], int], str]] = {
    "objects": (_objects, "list an object set: id, size, mass, hull count, status"),
    "scene": (_scene, "render one scene's observation in Jacquard's file naming"),
    "trial": (_trial, "run one given grasp (Jacquard line, pixels) in one scene and print the outcome"),
    "run": (_run, "benchmark a policy: every object in K poses, closed-loop trials, tables and CI"),
    "dataset": (_dataset, "generate a Jacquard-style dataset labelled by simulated trials"),
    "train": (_train, "train a learned policy's weights on a data set (seeded, checkpointed, resumable)"),
    "eval-rect": (_eval_rect, "rectangle metric (IoU > 25%, angle < 30 deg) on a dataset, with its agreement with trials"),
    "assets": (_assets, "decompose a set with CoACD into assets/ (what ships with the project)"),
    "compare": (_compare, "paired comparison of two runs of the same scenes: 2x2 table, exact McNemar p, per object"),
    "report": (_report, "report.md and a self-contained report.html of one run, or a comparison of several"),
    "gate": (_gate, "CI gate: exit 1 when a run's success is significantly below a baseline's (one-sided test)"),
}


# Verbs that only read result files: they must work where MuJoCo cannot render.
NO_SIMULATOR = frozenset({"compare", "gate", "report"})


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench", description="graspbench: simulated grasp trials in MuJoCo")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("objects", help=COMMANDS["objects"][1])
    _add_set_args(p, positional=True)
    p.add_argument("--limit", type=int, default=0)
    p = sub.add_parser("scene", help=COMMANDS["scene"][1])
    _add_set_args(p)
    _add_physics(p)
    p.add_argument("--object", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p = sub.add_parser("trial", help=COMMANDS["trial"][1])
    _add_set_args(p)
    _add_physics(p)
    p.add_argument("--object", required=True)
    p.add_argument("--seed", type=int, default=0, help="scene seed (trials.jsonl's scene_seed)")
    p.add_argument("--grasp", required=True, help='"x;y;theta;opening;jaw" in pixels and degrees')
    p.add_argument("--robot", choices=list(ROBOTS), default="ur5")
    p.add_argument("--jaw", type=float, default=0, help="finger width in cm (default: nearest to the line's jaw)")
    p.add_argument("--frames", default="", help="save a side view (PNG) after each phase into this folder")
    p = sub.add_parser("run", help=COMMANDS["run"][1])
    p.add_argument("--policy", default="centroid", help="registered name or package.module:Class")
    _add_policy_opt(p)
    p.add_argument("--split", default="", help="DATA_DIR:NAME: only the objects of a data set's object-wise "
                                               "split (e.g. data/random500:test)")
    _add_set_args(p)
    _add_physics(p)
    p.add_argument("--poses", type=int, default=5, help="stable poses per object (5: see README, Statistics)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--robot", choices=list(ROBOTS), default="ur5")
    p.add_argument("--out", default="")
    p.add_argument("--limit", type=int, default=0, help="only the first N objects")
    p.add_argument("--allow-mask", action=argparse.BooleanOptionalAction, default=True,
                   help="give policies the object mask (Jacquard does); recorded with results")
    p.add_argument("--jaw", type=float, default=2.0, choices=[1.0, 2.0, 3.0, 4.0, 6.0],
                   help="finger width in cm (Jacquard's jaw sizes)")
    p.add_argument("--replan-hz", type=float, default=0.0,
                   help="closed loop: re-plan from a wrist camera this often during the approach (0: open loop)")
    p.add_argument("--nudge", default="none", choices=["none", "push", "turn"],
                   help="push or turn the object (seeded) after the first observation, so an open-loop plan goes stale")
    p.add_argument("--observations", action=argparse.BooleanOptionalAction, default=True,
                   help="save each trial's observation (JPEG, ~6 KB) in OUT/observations/ for `bench report`")
    p.add_argument("--video", default="none", choices=["none", "failures", "all"],
                   help="side-camera MP4s of failed (or all) trials in OUT/videos/, linked from `bench report`")
    p.add_argument("--plan-time-limit", type=float, default=60.0, metavar="S",
                   help="a plan that takes longer fails its trial with policy_error (0: none); recorded")
    p.add_argument("--shared-planner", action="store_true",
                   help="the parent holds the policy (e.g. a network on the GPU) and plans for every worker, "
                        "batching requests that arrive together (plan_batch); workers only simulate")
    _add_execution(p)
    p = sub.add_parser("dataset", help=COMMANDS["dataset"][1])
    p.add_argument("--objects", default="random")
    _add_units(p)
    _add_physics(p)
    p.add_argument("--scenes-per-object", type=int, default=2)
    p.add_argument("--out", required=True)
    p.add_argument("--limit", type=int, default=0, help="only the first N objects")
    _add_execution(p)
    p.add_argument("--candidates", type=int, default=100, help="grasp candidates per image")
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("eval-rect", help=COMMANDS["eval-rect"][1])
    p.add_argument("--policy", default="centroid")
    _add_policy_opt(p)
    p.add_argument("--data", required=True, help="a dataset made by `bench dataset`, or a Jacquard folder")
    p.add_argument("--split", default="test", choices=["train", "val", "test", "all"])
    p.add_argument("--split-kind", default="object_wise", choices=["object_wise", "image_wise"])
    p.add_argument("--out", default="")
    p.add_argument("--robot", choices=list(ROBOTS), default="floating")
    p.add_argument("--sim", action=argparse.BooleanOptionalAction, default=True,
                   help="also run each top grasp in its scene (generated data only)")
    p.add_argument("--allow-mask", action=argparse.BooleanOptionalAction, default=True)
    _add_units(p)
    _add_physics(p, friction_default=None)
    p = sub.add_parser("assets", help=COMMANDS["assets"][1])
    p.add_argument("--objects", default="ycb")
    _add_execution(p)
    p.add_argument("--limit", type=int, default=0)
    p = sub.add_parser("train", help=COMMANDS["train"][1])
    p.add_argument("policy", help="a trainable policy (ddnet)")
    p.add_argument("--data", required=True, help="a data set made by `bench dataset` (or a Jacquard folder)")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--out", default="", help="checkpoints and weights (default results/train/POLICY)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=10)
    p.add_argument("--device", default="auto", help="auto (CUDA if available), cpu or cuda")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: all cores)")
    p.add_argument("--model-opt", action="append", default=[], metavar="KEY=VALUE",
                   help="model option (repeatable): backbone=hourglass|resnet, input_mode=rgd|rgbd|depth, "
                        "input_size, channels, depth")
    p.add_argument("--export", default="final", choices=["final", "best"],
                   help="export the final epoch's weights (default) or the best-validated epoch's")
    p.add_argument("--install", action="store_true",
                   help="copy the weights into policies/POLICY/weights/ (what the package ships)")
    p = sub.add_parser("compare", help=COMMANDS["compare"][1])
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--partial", action="store_true", help="compare only the scenes both runs have")
    _add_allow_crashed(p)
    p.add_argument("--json", default="", help="also write the comparison as JSON to this file")
    p = sub.add_parser("report", help=COMMANDS["report"][1])
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="`bench run` folders (finished or partial)")
    p.add_argument("--out", default="", help="default: RUN_DIR/report (one run) or results/reports/A_vs_B")
    p.add_argument("--no-trials", action="store_true", help="leave out the per-trial pictures (a smaller file)")
    p = sub.add_parser("gate", help=COMMANDS["gate"][1])
    p.add_argument("run", help="a `bench run` folder (or its trials.jsonl)")
    p.add_argument("--baseline", default="", help="a baseline file (--write-baseline), run folder or trials.jsonl")
    p.add_argument("--alpha", type=float, default=0.01, help="significance level of the one-sided test (default 0.01)")
    p.add_argument("--write-baseline", default="", metavar="FILE",
                   help="instead of gating, write RUN's per-trial outcomes as a baseline file to commit")
    p.add_argument("--json", default="", help="also write the verdict as JSON to this file")
    _add_allow_crashed(p)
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
    problem = None if args.command in NO_SIMULATOR else _check_gl()
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        if args.command not in NO_SIMULATOR:
            from bench.cache import check_cache_root

            check_cache_root()  # an unusable GRASPBENCH_CACHE: one line now, not a traceback from a worker
        return COMMANDS[args.command][0](args)
    except BenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: what finished is saved; run the same command again to resume", file=sys.stderr)
        return 130
