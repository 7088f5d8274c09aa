"""`bench select POLICY RUN --data DATA`: choose a training run's weights by simulated success.

A rectangle metric on a few dozen validation images is too noisy to pick an epoch with (one
image is 1.6 points at 64). Instead every snapshot the run kept (`bench train --snapshot-every
N`: RUN/snapshots/epoch_NNN), and its final weights (once: when they are the last snapshot's copy,
only under the snapshot's label, recorded as `final_is`), are run as the policy on the data set's
validation objects, enough poses for at least `min_scenes` scenes (UR5 by default), all on the
same scenes. With several `--data` sets (a training on their union), each set's validation
objects are run, and a candidate's successes are the sum over the sets. The snapshot with the
most successes wins (ties: the later epoch, trained longer); each run folder
(RUN/selection/LABEL, or RUN/selection/SET/LABEL with several sets) resumes like any `bench run`. The chosen weights go
to RUN/selected/ with the training record extended by the selection; `--install` ships them.
`--depth stereo` runs the validation scenes with the data set's stereo head measuring the depth
(RUN/selection-stereo/...), `--depth both` runs them both ways and sums each candidate's successes:
how weights trained on stereo or mixed depth are chosen for the depth they will see.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass, replace
from pathlib import Path

from bench.errors import BenchError
from bench.results.runs import SELECTION_FILE, SELECTION_FOLDERS, SHIPPED_LABEL

DEPTHS = ("perfect", "stereo", "both")
AGAINST_LABEL = SHIPPED_LABEL  # the incumbent's runs: RUN/<folder>/[SET/]shipped, never a candidate
BEATS_P = 0.05  # install only weights better than the shipped ones at this significance (paired)
# The names of policies.training's files (its loop is not imported: the harness starts without torch;
# bench.storage, which lists and copies weights, imports none).
SNAPSHOTS, WEIGHTS_FILE, CONFIG_FILE, RECORD_FILE = "snapshots", "model.safetensors", "config.json", "training.json"


@dataclass(frozen=True)
class SelectConfig:
    split: str = "val"
    min_scenes: int = 200
    robot: str = "ur5"
    seed: int = 0
    depth: str = "perfect"  # perfect, stereo, or both: the depth the validation runs give the policy
    # Only the snapshots of this epoch or later are candidates (the final export always is): a long run's
    # early snapshots, at the schedule's high rate, are not weights to ship, and each costs a candidate's scenes.
    from_epoch: int = 0

    def __post_init__(self) -> None:
        if self.depth not in DEPTHS:
            raise BenchError(f"depth must be one of {', '.join(DEPTHS)}, not {self.depth!r}")

    def depths(self) -> list[str]:
        return ["perfect", "stereo"] if self.depth == "both" else [self.depth]


def candidates(run: Path, from_epoch: int = 0) -> dict[str, Path]:
    """Epoch label -> weights folder: every snapshot of epoch `from_epoch` or later, and the final
    export (`final`) unless it is one of those snapshots' copy (the last epoch's snapshot and the
    final export are the same weights)."""
    from bench.storage import has_weights

    every = {p.name: p for p in sorted((run / SNAPSHOTS).glob("epoch_*")) if has_weights(p)}
    found = {label: p for label, p in every.items() if _epoch_of(label, run) >= from_epoch}
    final = run / "weights"
    if has_weights(final) and final_copy_of(run, found) is None:
        found["final"] = final
    if not found:
        if every:
            raise BenchError(f"{run}: no snapshot of epoch {from_epoch} or later (the last is {max(every)}) and no "
                             "weights/: lower --from-epoch")
        raise BenchError(f"{run}: no snapshots ({SNAPSHOTS}/epoch_NNN) and no weights/: train with --snapshot-every N")
    return found


def final_copy_of(run: Path, snapshots: dict[str, Path]) -> str | None:
    """The snapshot whose weights and config are byte for byte the final export's, if one is:
    running both would spend a candidate's scenes on the same network twice."""
    from bench.storage import has_weights, weights_digest

    final = run / "weights"
    if not has_weights(final):
        return None
    digest, config = weights_digest(final), (final / CONFIG_FILE).read_bytes()
    for label, folder in snapshots.items():
        if label != "final" and has_weights(folder) and weights_digest(folder) == digest and \
                (folder / CONFIG_FILE).read_bytes() == config:
            return label
    return None


def _dataset_config(data: Path) -> dict:
    from bench.data.scenes import dataset_config

    config = dataset_config(data)
    if config is None:
        raise BenchError(f"{data}: no dataset.json (a data set made by `bench dataset` is needed: its objects are simulated)")
    return config


def _stereo_head(data: Path, config: dict, scene):
    """The head a stereo validation measures with: the one the data set was made with (`bench
    dataset --depth stereo` records it), else its camera profile's."""
    from bench.camera import CAMERAS
    from bench.sim.stereo import StereoHead, stereo_head

    if config.get("stereo"):
        return StereoHead(**config["stereo"])
    for name, camera in CAMERAS.items():
        if camera == scene.camera:
            return stereo_head(name)
    raise BenchError(f"{data}: its camera is no camera profile's, so no stereo head is known for it (--depth stereo)")


def validation_config(policy: str, data: Path, cfg: SelectConfig, depth: str = "perfect"):
    """The run that scores weights on `data`'s validation objects with `depth` (perfect or stereo):
    a RunConfig (without the weights), the number of objects, and the poses per object for at
    least cfg.min_scenes scenes."""
    from bench.engine.benchmark import RunConfig, select_objects
    from bench.data.scenes import scene_config_of

    config = _dataset_config(Path(data))
    objects, units = config["objects"], config.get("units")
    scene = scene_config_of(config)  # the scenes as the data set rendered and judged them
    stereo = _stereo_head(Path(data), config, scene) if depth == "stereo" else None
    base = RunConfig(policy=policy, objects=objects, units=units, split=f"{data}:{cfg.split}", robot=cfg.robot,
                     seed=cfg.seed, scene=scene, stereo=stereo)
    n_objects = len(select_objects(base))
    return replace(base, poses=max(1, math.ceil(cfg.min_scenes / n_objects))), n_objects


def run_on_validation(base, weights: Path, out: Path, show_progress: bool = True, execution=None) -> dict:
    """One candidate's validation run (resumes); its summary."""
    from bench.engine.benchmark import run_benchmark

    return run_benchmark(replace(base, policy_options={"weights": str(Path(weights).resolve())}), out,
                         show_progress=show_progress, save_observations=False, execution=execution)


def select(policy: str, run: Path, data: Path | list[Path], cfg: SelectConfig, show_progress: bool = True,
           execution=None, against: Path | None = None) -> dict:
    """Run every candidate on the same validation scenes, pick one, export it (module docstring).
    `data`: one data set or several; `execution`: a bench.execution.ExecConfig (workers), which
    changes no result; `against`: a weights folder (the shipped one) also run on those scenes, not a
    candidate: the record gets the chosen weights' paired comparison with it (`chosen_vs_shipped`)."""
    from bench.stats import mcnemar_exact

    run = Path(run)
    sets = [Path(d) for d in data] if isinstance(data, (list, tuple)) else [Path(data)]
    found = candidates(run, cfg.from_epoch)
    bases = [(d, depth, *validation_config(policy, d, cfg, depth)) for d in sets for depth in cfg.depths()]
    results = {label: _run_candidate(label, weights, run, bases, len(sets) > 1, show_progress, execution)
               for label, weights in found.items()}
    order = sorted(results, key=lambda k: (results[k]["successes"], _epoch_of(k, run)))
    chosen = order[-1]
    doc = {"policy": policy, "data": [str(d) for d in sets] if len(sets) > 1 else str(sets[0]), "split": cfg.split,
           "validation": [{"data": str(d), "objects": base.objects, "validation_objects": n, "poses": base.poses,
                           **({} if depth == "perfect" else {"depth": depth})}
                          for d, depth, base, n in bases],
           "validation_objects": sum(n for _, depth, _, n in bases if depth == cfg.depths()[0]),
           "robot": cfg.robot, "seed": cfg.seed,
           **({} if cfg.depth == "perfect" else {"depth": cfg.depth}),
           **({"from_epoch": cfg.from_epoch} if cfg.from_epoch else {}),
           "candidates": results, "chosen": chosen, "chosen_epoch": _epoch_of(chosen, run)}
    final = "final" if "final" in results else final_copy_of(run, found)
    if final is not None and final != "final":
        doc["final_is"] = final  # the final export is this snapshot's weights: run once, under its label
    if final is not None and chosen != final:
        chosen_only, final_only = _discordant(results[chosen]["runs"], results[final]["runs"])
        doc["chosen_vs_final"] = {"p_value": mcnemar_exact(chosen_only, final_only), "chosen_only": chosen_only,
                                  "final_only": final_only}
    if against is not None:  # the incumbent on the same scenes: is the chosen one better (paired)?
        shipped = _run_candidate(AGAINST_LABEL, Path(against), run, bases, len(sets) > 1, show_progress, execution)
        doc[AGAINST_LABEL] = shipped
        doc[f"chosen_vs_{AGAINST_LABEL}"] = paired_against(results[chosen], shipped, bases)
    _export(found[chosen], run, doc)
    (run / SELECTION_FILE).write_text(json.dumps(doc, indent=2) + "\n")
    return doc


def _run_candidate(label: str, weights: Path, run: Path, bases: list, several_sets: bool, show_progress: bool,
                   execution) -> dict:
    """One set of weights on every validation run (RUN/<depth folder>/[SET/]LABEL); its summed record
    (and each depth's, when there are two)."""
    r = {"weights": str(weights), "runs": [], "successes": 0, "trials": 0, "unsettled": 0}
    depths = list(dict.fromkeys(depth for _, depth, _, _ in bases))
    if len(depths) > 1:
        r["by_depth"] = {depth: {"successes": 0, "trials": 0} for depth in depths}
    for d, depth, base, _ in bases:
        out = run / SELECTION_FOLDERS[depth] / (f"{d.name}/{label}" if several_sets else label)
        summary = run_on_validation(base, weights, out, show_progress, execution)
        if summary.get("crashed"):  # a harness fault must not decide between two sets of weights
            raise BenchError(f"{out}: {summary['crashed']} trials crashed (see its trials.jsonl); run the same "
                             "command again to retry them")
        r["runs"].append(str(out))
        r["successes"] += summary["successes"]
        r["trials"] += summary["trials"]
        r["unsettled"] += len(summary.get("unsettled_scenes", []))
        if "by_depth" in r:
            r["by_depth"][depth]["successes"] += summary["successes"]
            r["by_depth"][depth]["trials"] += summary["trials"]
    return r


def _discordant(runs_a: list[str], runs_b: list[str]) -> tuple[int, int]:
    """Scenes only A grasps and scenes only B grasps, summed over pairs of runs on the same scenes."""
    from bench.results.compare import compare_runs

    tables = [compare_runs(Path(a), Path(b), allow_partial=True)["table"] for a, b in zip(runs_a, runs_b)]
    return sum(t["a_only"] for t in tables), sum(t["b_only"] for t in tables)


def paired_against(chosen: dict, other: dict, bases: list) -> dict:
    """The chosen weights against other weights on the same validation scenes: the discordant scenes
    (McNemar's exact test) over all runs and per depth, and whether the chosen ones win (more scenes
    only they grasp, p < BEATS_P, and no depth where they lose at that significance)."""
    from bench.stats import mcnemar_exact

    by_depth: dict[str, tuple[int, int]] = {}
    for depth in dict.fromkeys(depth for _, depth, _, _ in bases):
        runs = [i for i, (_, d, _, _) in enumerate(bases) if d == depth]
        by_depth[depth] = _discordant([chosen["runs"][i] for i in runs], [other["runs"][i] for i in runs])
    chosen_only, other_only = (sum(c[i] for c in by_depth.values()) for i in (0, 1))
    p = mcnemar_exact(chosen_only, other_only)
    per_depth = {depth: {"p_value": mcnemar_exact(a, b), "chosen_only": a, f"{AGAINST_LABEL}_only": b}
                 for depth, (a, b) in by_depth.items()}
    # A win summed over two depths must not hide a significant loss at one (the benchmark's default is perfect).
    loses_at = [d for d, (a, b) in by_depth.items() if b > a and per_depth[d]["p_value"] < BEATS_P]
    return {"p_value": p, "chosen_only": chosen_only, f"{AGAINST_LABEL}_only": other_only,
            "beats": chosen_only > other_only and p < BEATS_P and not loses_at, "loses_at": loses_at,
            "by_depth": per_depth}


def keep_runs(run: Path, doc: dict, dest: Path) -> None:
    """DEST/: the chosen weights' validation runs, and the shipped weights' if they ran, in RUN's layout
    (selection/[SET/]LABEL, selection-stereo/...), with selection.json naming them relative to DEST: the
    per-scene record a table or a paired test is remade from once RUN is gone (results/train is not
    committed)."""
    run, dest = Path(run), Path(dest)
    kept = json.loads(json.dumps(doc))
    entries = [kept["candidates"][kept["chosen"]]] + ([kept[AGAINST_LABEL]] if AGAINST_LABEL in kept else [])
    for entry in entries:
        for i, folder in enumerate(entry["runs"]):
            rel = Path(folder).relative_to(run)
            shutil.rmtree(dest / rel, ignore_errors=True)
            shutil.copytree(folder, dest / rel)
            entry["runs"][i] = str(rel)
    kept["candidates"] = {k: {key: v[key] for key in ("successes", "trials", "unsettled", "by_depth") if key in v}
                          | ({"runs": v["runs"]} if k == kept["chosen"] else {}) for k, v in kept["candidates"].items()}
    (dest / SELECTION_FILE).write_text(json.dumps(kept, indent=2) + "\n")


def _epoch_of(label: str, run: Path) -> int:
    if label == "final":
        record = run / "weights" / RECORD_FILE
        return int(json.loads(record.read_text()).get("exported_epoch", 0)) if record.is_file() else 0
    return int(label.split("_")[1])


def _export(weights: Path, run: Path, doc: dict) -> None:
    """RUN/selected/: the chosen weights, their config, and the run's record with the selection."""
    target = run / "selected"
    from bench.storage import copy_weights

    copy_weights(weights, target)
    shutil.copy2(weights / CONFIG_FILE, target / CONFIG_FILE)
    final_record = run / "weights" / RECORD_FILE
    record = json.loads(final_record.read_text()) if final_record.is_file() else {}
    record.update({"exported_epoch": doc["chosen_epoch"], "export": "selected by simulated success (bench select)",
                   "selection": {k: v for k, v in doc.items() if k != "candidates"}
                   | {"candidates": {k: {key: v[key] for key in ("successes", "trials", "by_depth") if key in v}
                                     for k, v in doc["candidates"].items()}}})
    (target / RECORD_FILE).write_text(json.dumps(record, indent=2) + "\n")
