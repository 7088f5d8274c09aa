"""`bench` command line: it only parses arguments; each verb's work is the `main(args)` of its
module in bench.commands. Every user-facing error is one line on stderr and a non-zero exit
(2: bad input or setup; 3: a run that finished with crashed units, see bench.arguments)."""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
from collections.abc import Callable

from bench.arguments import (
    add_allow_crashed,
    add_clutter,
    add_depth,
    add_execution,
    add_physics,
    add_policy_opt,
    add_set_args,
    add_units,
)
from bench.errors import BenchError
from bench.sim.robot import ROBOTS

# verb -> (its module, which holds main(args), and its one-line help). Modules are imported
# only for the verb that runs, so that `bench gate` and friends start without MuJoCo.
COMMANDS: dict[str, tuple[str, str]] = {
    "objects": ("bench.commands.objects", "list an object set: id, size, mass, hull count, status"),
    "scene": ("bench.commands.scene", "render one scene's observation in Jacquard's file naming"),
    "trial": ("bench.commands.trial", "run one given grasp (Jacquard line, pixels) in one scene and print the outcome"),
    "replay": ("bench.commands.replay", "replay one trial of a run from its folder alone, bit for bit, and check it"),
    "run": ("bench.commands.run", "benchmark a policy: every object in K poses, closed-loop trials, tables and CI"),
    "dataset": ("bench.commands.dataset", "generate a Jacquard-style dataset labelled by simulated trials"),
    "labels": ("bench.commands.labels",
               "pack a labelled data set's labels into one small archive, or restore the set from one (images re-rendered)"),
    "train": ("bench.commands.train", "train a learned policy's weights on a data set (seeded, checkpointed, resumable)"),
    "select": ("bench.commands.select",
               "choose a training run's snapshot by simulated success on the data set's validation objects"),
    "eval-rect": ("bench.commands.eval_rect",
                  "rectangle metric (IoU > 25%, angle < 30 deg) on a dataset, with its agreement with trials"),
    "import-weights": ("bench.commands.import_weights",
                       "import a published GR-ConvNet / GG-CNN checkpoint into a weights folder, running no code from it"),
    "difficulty": ("bench.commands.difficulty",
                   "grade objects: each one's shape complexity and the share of its sampled grasps that hold"),
    "assets": ("bench.commands.assets", "decompose a set with CoACD into assets/ (what ships with the project)"),
    "compare": ("bench.commands.compare",
                "paired comparison of two runs of the same scenes: 2x2 table, exact McNemar p, per object"),
    "report": ("bench.commands.report", "report.md and a self-contained report.html of one run, or a comparison of several"),
    "gate": ("bench.commands.gate", "CI gate: exit 1 when a run's success is significantly below a baseline's (one-sided test)"),
}


# Verbs that only read result files: they must work where MuJoCo cannot render.
NO_SIMULATOR = frozenset({"compare", "gate", "report", "import-weights"})


def _help(verb: str) -> str:
    return COMMANDS[verb][1].replace("%", "%%")  # argparse formats help strings with %


def _verb_main(verb: str) -> Callable[[argparse.Namespace], int]:
    return importlib.import_module(COMMANDS[verb][0]).main


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bench", description="graspbench: simulated grasp trials in MuJoCo")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("objects", help=_help("objects"))
    add_set_args(p, positional=True)
    p.add_argument("--limit", type=int, default=0)
    p = sub.add_parser("scene", help=_help("scene"))
    add_set_args(p)
    add_physics(p)
    add_depth(p)
    p.add_argument("--object", default="", help="the object (--scene single)")
    add_clutter(p)
    p.add_argument("--index", type=int, default=0, help="pile or packed: which scene of a run seeded --seed")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p = sub.add_parser("trial", help=_help("trial"))
    add_set_args(p)
    add_physics(p)
    add_depth(p)
    p.add_argument("--object", required=True)
    p.add_argument("--seed", type=int, default=0, help="scene seed (trials.jsonl's scene_seed)")
    p.add_argument("--grasp", required=True, help='"x;y;theta;opening;jaw" in pixels and degrees')
    p.add_argument("--robot", choices=list(ROBOTS), default="ur5")
    p.add_argument("--jaw", type=float, default=0, help="finger width in cm (default: nearest to the line's jaw)")
    p.add_argument("--frames", default="", help="save a side view (PNG) after each phase into this folder")
    p = sub.add_parser("replay", help=_help("replay"))
    p.add_argument("run", metavar="RUN_DIR", help="a `bench run` folder")
    p.add_argument("--object", default="", help="the trial's object id")
    p.add_argument("--pose", type=int, default=None, help="the trial's pose index")
    p.add_argument("--scene", type=int, default=None, help="a clutter run: the scene's index (with --attempt)")
    p.add_argument("--attempt", type=int, default=None, help="a clutter run: the attempt's index in its scene")
    p.add_argument("--with-policy", action="store_true",
                   help="re-plan with the run's policy instead of executing the recorded grasp (always so for "
                        "closed-loop runs)")
    p.add_argument("--frames", default="", help="save a side view (PNG) after each phase into this folder")
    p = sub.add_parser("run", help=_help("run"))
    p.add_argument("--policy", default="centroid", help="registered name or package.module:Class")
    add_policy_opt(p)
    p.add_argument("--split", default="", help="DATA_DIR:NAME: only the objects of a data set's object-wise "
                                               "split (e.g. data/random500:test)")
    add_set_args(p)
    add_physics(p)
    add_depth(p)
    p.add_argument("--poses", type=int, default=5, help="stable poses per object (5: see docs/results.md)")
    add_clutter(p)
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
    p.add_argument("--repeats", type=int, default=1, metavar="K",
                   help="graded verdicts: execute each planned grasp K more times in its scene, each perturbed "
                        "(seeded), and record success_probability (1: the one-shot trial only; docs/results.md, Graded verdicts)")
    p.add_argument("--perturb", default="", metavar="POS_MM,ROT_DEG,FRICTION_FRAC[,OBJ_MM,OBJ_DEG]",
                   help="root-mean-square perturbation of a repeat: gripper position and yaw, relative friction, "
                        "object shift and turn (default: the cited figures of bench.sim.trial.graded)")
    p.add_argument("--friction-grade", action="store_true",
                   help="for each success, the lowest pad friction (down to 0.1) at which it still succeeds, "
                        "by bisection (min_friction), and the summary's friction curve and AP")
    p.add_argument("--observations", action=argparse.BooleanOptionalAction, default=True,
                   help="save each trial's observation (JPEG, ~6 KB) in OUT/observations/ for `bench report`")
    p.add_argument("--video", default="none", choices=["none", "failures", "all"],
                   help="side-camera MP4s of failed (or all) trials in OUT/videos/, linked from `bench report`")
    p.add_argument("--plan-time-limit", type=float, default=60.0, metavar="S",
                   help="a plan that takes longer fails its trial with policy_error (0: none); recorded")
    p.add_argument("--shared-planner", action="store_true",
                   help="the parent holds the policy (e.g. a network on the GPU) and plans for every worker, "
                        "batching requests that arrive together (plan_batch); workers only simulate")
    add_execution(p)
    p = sub.add_parser("dataset", help=_help("dataset"))
    p.add_argument("--objects", default="random")
    add_units(p)
    add_physics(p)
    add_depth(p)
    p.add_argument("--scenes-per-object", type=int, default=2)
    add_clutter(p)
    p.add_argument("--out", required=True)
    p.add_argument("--limit", type=int, default=0, help="only the first N objects")
    add_execution(p)
    p.add_argument("--candidates", type=int, default=100, help="grasp candidates per image")
    p.add_argument("--jaw-sizes", default=None, metavar="M,M,...",
                   help="the jaw widths (metres) a positive is retested with, a grasps.txt line per width that "
                        "holds; default Jacquard's five (0.01,0.02,0.03,0.04,0.06)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rerender", default="", metavar="SRC",
                   help="re-render the labelled data set SRC through --camera and --appearance instead of labelling: "
                        "its scenes, labels and split carried over, no trial run (objects, poses, physics: SRC's)")
    p = sub.add_parser("labels", help=_help("labels"))
    p.add_argument("action", choices=["pack", "restore"],
                   help="pack: SOURCE is a data set, DEST the .tar.xz to write; restore: SOURCE is a pack, DEST the "
                        "data set folder to make (its images rendered again from the recorded scenes; resumes)")
    p.add_argument("source")
    p.add_argument("dest")
    add_execution(p)
    p = sub.add_parser("eval-rect", help=_help("eval-rect"))
    p.add_argument("--policy", default="centroid")
    add_policy_opt(p)
    p.add_argument("--data", required=True, help="a dataset made by `bench dataset`, or a Jacquard folder")
    p.add_argument("--split", default="test", choices=["train", "val", "test", "all"])
    p.add_argument("--split-kind", default="object_wise", choices=["object_wise", "image_wise"])
    p.add_argument("--out", default="")
    p.add_argument("--robot", choices=list(ROBOTS), default="floating")
    p.add_argument("--sim", action=argparse.BooleanOptionalAction, default=True,
                   help="also run each top grasp in its scene (generated data only)")
    p.add_argument("--allow-mask", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument("--camera", default="jacquard", choices=["graspbench", "jacquard", "realsense-d435"],
                   help="a real Jacquard folder's intrinsics, at its images' size (default: Jacquard's own; "
                        "generated datasets carry theirs)")
    p.add_argument("--jaw-in-iou", default="truth", choices=["truth", "policy"],
                   help="truth (default): each IoU uses the ground truth's jaw, so a policy's jaw choice cannot move "
                        "its score; policy: the jaw as the policy returned it")
    p.add_argument("--limit", type=int, default=0, help="only the first N objects' images (0: all)")
    add_units(p)
    add_physics(p, of_dataset=True)
    add_depth(p)
    p = sub.add_parser("import-weights", help=_help("import-weights"))
    p.add_argument("arch", choices=["grconvnet", "ggcnn", "ggcnn2"], help="the published architecture")
    p.add_argument("file", help="the authors' checkpoint: a whole pickled torch module (legacy or zip format) or a state dict")
    p.add_argument("--out", required=True, help="the weights folder to write (then: --policy-opt weights=OUT)")
    p = sub.add_parser("difficulty", help=_help("difficulty"))
    add_set_args(p)
    p.add_argument("--limit", type=int, default=0, help="only the first N objects")
    p.add_argument("--poses", type=int, default=3, help="settled poses per object")
    p.add_argument("--candidates", type=int, default=24, help="sampled antipodal candidates per pose")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="DIR: difficulty.csv, difficulty.json and the labels (labels/)")
    add_execution(p)
    p = sub.add_parser("assets", help=_help("assets"))
    p.add_argument("--objects", default="ycb")
    add_execution(p)
    p.add_argument("--limit", type=int, default=0)
    p = sub.add_parser("train", help=_help("train"))
    p.add_argument("policy", help="a trainable policy (ddnet)")
    p.add_argument("--data", required=True, action="append",
                   help="a data set made by `bench dataset` (or a Jacquard folder); repeat it to train on several")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--max-train-images", type=int, default=0, metavar="N",
                   help="train on about N images, whole objects in a seeded order (a learning curve's sizes)")
    p.add_argument("--out", default="", help="checkpoints and weights (default results/train/POLICY)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt (or OUT/checkpoint.pt.parts/, the pieces of one above 19 MiB)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=10)
    p.add_argument("--device", default="auto", help="auto (CUDA if available), cpu or cuda")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: all cores)")
    p.add_argument("--model-opt", action="append", default=[], metavar="KEY=VALUE",
                   help="model option (repeatable): backbone=hourglass|resnet|resnet18|resnet34|resnet50|resnet101|hourglass104, "
                        "width (the paper backbones'), input_mode=rgd|rgbd|gd|depth, "
                        "input_size, channels, depth")
    p.add_argument("--export", default="final", choices=["final", "best"],
                   help="export the final epoch's weights (default) or the best-validated epoch's")
    p.add_argument("--install", action="store_true",
                   help="copy the weights into policies/POLICY/weights/ (what the package ships)")
    p.add_argument("--lr", type=float, default=2.5e-4, help="Adam's learning rate (default 2.5e-4, the DD-Net paper's)")
    p.add_argument("--warmup-epochs", type=float, default=0.0, help="linear warm-up from lr/100 over this many epochs")
    p.add_argument("--decay", default="none", choices=["none", "cosine", "step"],
                   help="after the warm-up: none (constant, default), cosine, or step (x0.1 at half) down to lr/100 "
                        "at --decay-epochs, constant after")
    p.add_argument("--decay-epochs", type=int, default=0, help="the epoch where the decay ends")
    p.add_argument("--snapshot-every", type=int, default=0, metavar="N",
                   help="also keep the weights every N epochs in OUT/snapshots/ (for `bench select`)")
    p.add_argument("--validate-every", type=int, default=1, metavar="N",
                   help="the rectangle-metric validation every N epochs (0: only after the last), always after the last")
    p.add_argument("--depth", default="perfect", choices=["perfect", "stereo", "mixed"],
                   help="the depth images to train on: perfect (default), stereo (a data set made with --depth "
                        "stereo), or mixed (each image's stereo depth for half of them)")
    p = sub.add_parser("select", help=_help("select"))
    p.add_argument("policy", help="a trainable policy (ddnet, ggcnn, grconvnet, dexnet)")
    p.add_argument("run", help="a `bench train` output folder with snapshots/ (--snapshot-every N)")
    p.add_argument("--data", required=True, action="append",
                   help="the data set it was trained on (its validation objects are run); repeat it for each of several")
    p.add_argument("--split", default="val", choices=["val", "test", "train"])
    p.add_argument("--min-scenes", type=int, default=200, help="poses per object enough for this many scenes")
    p.add_argument("--robot", choices=list(ROBOTS), default="ur5")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--depth", default="perfect", choices=["perfect", "stereo", "both"],
                   help="the depth the validation runs give the policy: perfect (default), stereo (the data set's "
                        "stereo head), or both (each candidate's successes summed over the two)")
    p.add_argument("--from-epoch", type=int, default=0, metavar="N",
                   help="only the snapshots of epoch N or later are candidates (the final weights always are)")
    p.add_argument("--against-shipped", action="store_true",
                   help="also run the shipped weights on the same scenes and compare the chosen ones with them (paired)")
    p.add_argument("--install", action="store_true",
                   help="copy the chosen weights into policies/POLICY/weights/ if they beat the shipped ones there "
                        "(paired, p < 0.05; implies --against-shipped)")
    p.add_argument("--force", action="store_true", help="with --install: install even if they do not beat them")
    p.add_argument("--keep-runs", default="", metavar="DIR",
                   help="copy the chosen (and shipped) weights' validation runs and the selection record to DIR")
    add_execution(p)
    p = sub.add_parser("compare", help=_help("compare"))
    p.add_argument("run_a")
    p.add_argument("run_b")
    p.add_argument("--partial", action="store_true", help="compare only the scenes both runs have")
    add_allow_crashed(p)
    p.add_argument("--json", default="", help="also write the comparison as JSON to this file")
    p = sub.add_parser("report", help=_help("report"))
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="`bench run` folders (finished or partial)")
    p.add_argument("--out", default="", help="default: RUN_DIR/report (one run) or results/reports/A_vs_B")
    p.add_argument("--no-trials", action="store_true", help="leave out the per-trial pictures (a smaller file)")
    p = sub.add_parser("gate", help=_help("gate"))
    p.add_argument("run", help="a `bench run` folder (or its trials.jsonl)")
    p.add_argument("--baseline", default="", help="a baseline file (--write-baseline), run folder or trials.jsonl")
    p.add_argument("--alpha", type=float, default=0.01, help="significance level of the one-sided test (default 0.01)")
    p.add_argument("--write-baseline", default="", metavar="FILE",
                   help="instead of gating, write RUN's per-trial outcomes as a baseline file to commit")
    p.add_argument("--json", default="", help="also write the verdict as JSON to this file")
    add_allow_crashed(p)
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


def warm_up_worker(verb: str, policy: str) -> None:
    """What a prestarted worker imports while the parent sets up: the verb's module (MuJoCo,
    the trial code) and the policy's (torch for the learned ones)."""
    importlib.import_module(COMMANDS[verb][0])
    if policy:
        from bench.policy import POLICIES

        target = POLICIES.get(policy, policy)
        importlib.import_module((target[0] if isinstance(target, tuple) else target).split(":")[0])


def _prestart(args: argparse.Namespace) -> None:
    """Local workers started before the verb's own imports, so that theirs overlap (bench.execution.backends.prestart_workers)."""
    packing = args.command == "labels" and args.action == "pack"  # the one action of such a verb with no workers
    if getattr(args, "workers", 0) > 0 and getattr(args, "backend", "") == "local" and not packing:
        from bench.execution.backends import prestart_workers

        prestart_workers(args.workers, functools.partial(warm_up_worker, args.command, getattr(args, "policy", "")))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command not in NO_SIMULATOR:
            _prestart(args)  # first: the workers' imports then overlap this process's own
            problem = _check_gl()
            if problem:
                print(f"error: {problem}", file=sys.stderr)
                return 2
            from bench.cache import check_cache_root

            check_cache_root()  # an unusable GRASPBENCH_CACHE: one line now, not a traceback from a worker
        return _verb_main(args.command)(args)
    except BenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: what finished is saved; run the same command again to resume", file=sys.stderr)
        return 130
    finally:
        from bench.execution.backends import discard_prestarted

        discard_prestarted()
