"""`bench dataset`: a Jacquard-style data set labelled by simulated trials (bench.labelling)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench.arguments import crash_exit, execution_config, scene_config
from bench.errors import BenchError
from bench.results.runs import SCENES_FILE


def main(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from bench.labelling.generate import DatasetConfig, generate

    from bench.sim.stereo import depth_config

    stereo = depth_config(args)
    if args.scene != "single":
        return _clutter(args, stereo)
    if args.objects_per_scene is not None or args.scenes is not None:
        raise BenchError("--objects-per-scene and --scenes need --scene pile or packed")
    if args.rerender:
        return _rerender(args, stereo)
    base = DatasetConfig()
    cfg = DatasetConfig(objects=args.objects, units=args.units, scenes_per_object=args.scenes_per_object,
                        seed=args.seed, limit=args.limit, sampler=replace(base.sampler, candidates=args.candidates),
                        scene=scene_config(args), jaw_sizes=jaw_sizes(args.jaw_sizes, base.jaw_sizes), stereo=stereo)
    result = generate(cfg, Path(args.out), execution=execution_config(args))
    print(json.dumps({k: v for k, v in result.items() if k not in ("config", "versions")}, indent=1))
    return crash_exit(result["crashed"], result["images"] + result["crashed"], "images",
                      f'the "crashed" lines of {Path(args.out) / SCENES_FILE}')


def jaw_sizes(text: str | None, default: tuple[float, ...]) -> tuple[float, ...]:
    """--jaw-sizes 0.02,0.06: the retest widths in metres, in the order given (each distinct, above zero)."""
    if text is None:
        return default
    try:
        sizes = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise BenchError(f"--jaw-sizes {text}: give jaw widths in metres separated by commas, e.g. 0.02,0.06") from None
    if not all(s > 0 for s in sizes) or len(set(sizes)) != len(sizes):
        raise BenchError(f"--jaw-sizes {text}: each width must be above zero and given once")
    return sizes


def _rerender(args: argparse.Namespace, stereo=None) -> int:
    from bench.errors import BenchError
    from bench.labelling.generate import DatasetConfig
    from bench.labelling.rerender import rerender
    from bench.sim.physics import DEFAULT_PHYSICS

    if args.physics != DEFAULT_PHYSICS or args.friction is not None:
        raise BenchError("--rerender keeps the physics its labels were simulated with: drop --physics and --friction")
    base = DatasetConfig()
    # Options that shape a labelling run: SRC's run already fixed them, so a value here would be silently unused.
    labelling = {"--objects": args.objects != base.objects, "--units": args.units is not None,
                 "--scenes-per-object": args.scenes_per_object != base.scenes_per_object,
                 "--seed": args.seed != base.seed, "--limit": args.limit != base.limit,
                 "--candidates": args.candidates != base.sampler.candidates, "--jaw-sizes": args.jaw_sizes is not None}
    given = [flag for flag, differs in labelling.items() if differs]
    if given:
        raise BenchError(f"--rerender carries SRC's objects, scenes and labels as they are: drop {', '.join(given)}")
    cfg = scene_config(args)  # only its camera and appearance are used: the rest is SRC's
    result = rerender(Path(args.rerender), Path(args.out), cfg.camera, cfg.appearance, execution=execution_config(args),
                      stereo=stereo)
    print(json.dumps({k: v for k, v in result.items() if k not in ("config", "versions", "framing")}, indent=1))
    return crash_exit(result["crashed"], result["images"] + result["crashed"], "images",
                      f'the "crashed" lines of {Path(args.out) / SCENES_FILE}')


def _clutter(args: argparse.Namespace, stereo=None) -> int:
    """bench dataset --scene pile|packed (bench.labelling.clutter)."""
    from dataclasses import replace

    from bench.labelling.clutter import ClutterDatasetConfig, generate_clutter
    from bench.sim.clutter import ClutterConfig

    if args.rerender:
        raise BenchError("--rerender re-renders single-object data sets; a clutter set is made again with --scene")
    base = ClutterDatasetConfig()
    if args.scenes_per_object != 2:
        raise BenchError("--scenes-per-object is for --scene single; a clutter set takes --scenes N")
    n = 5 if args.objects_per_scene is None else args.objects_per_scene
    if n < 1:
        raise BenchError(f"--objects-per-scene {n}: give at least 1")
    objects = args.objects
    cfg = ClutterDatasetConfig(objects=objects, units=args.units, clutter=ClutterConfig(kind=args.scene, objects_per_scene=n),
                               scenes=args.scenes if args.scenes is not None else base.scenes, seed=args.seed,
                               sampler=replace(base.sampler, candidates=args.candidates), scene=scene_config(args),
                               jaw_sizes=jaw_sizes(args.jaw_sizes, base.jaw_sizes), stereo=stereo)
    result = generate_clutter(cfg, Path(args.out), execution=execution_config(args))
    print(json.dumps({k: v for k, v in result.items() if k not in ("config", "versions")}, indent=1))
    return crash_exit(result["crashed"], result["images"] + result["crashed"], "images",
                      f'the "crashed" lines of {Path(args.out) / SCENES_FILE}')
