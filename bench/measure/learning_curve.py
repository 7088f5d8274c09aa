"""A learned policy's learning curve: simulated success on the validation objects against the
training images (at fixed iterations) and against the iterations (at fixed data).

    python -m bench.measure.learning_curve ddnet --data data/random400 --out results/curves/ddnet \\
        --sizes 100,200,400,800 --iterations 2000 --iteration-points 500,1000,2000,4000

Data points: one `bench train` per size (`--max-train-images`, nested object subsets), each for
the same number of optimiser steps (epochs = iterations / steps per epoch, rounded up). Iteration
points: one training on every training image with a snapshot at each point's epoch. Every
point's weights run as the policy on the first data set's validation objects (bench.engine.
selection: UR5, the same scenes for every point, `--min-scenes`). Trainings and runs resume, so the
study can be stopped and started again; `curve.json` and `curve.md` are rewritten from what has
finished each time, and a point already in `curve.json` (the same study) is neither trained nor run
again, so committing `curve.json` carries the study to another machine without its weights. Which limit binds is read from the two curves:
a curve still rising at its last point is the limit.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from bench.errors import BenchError
from bench.results.runs import format_rate
from bench.stats import wilson_interval

CURVE_FILE = "curve.json"


def _train(policy: str, data: list[Path], out: Path, epochs: int, batch_size: int, max_images: int,
           snapshot_every: int, threads: int, device: str, model_opts: dict[str, str], show_progress: bool) -> dict:
    from bench.policy import TRAINERS, import_factory
    from bench.storage import exists_parted
    from policies.training.loop import CHECKPOINT, TrainConfig, train

    task = import_factory(policy, TRAINERS[policy])(model_opts)
    # No rectangle-metric validation before the last epoch: the points are scored in simulation.
    cfg = TrainConfig(epochs=epochs, batch_size=batch_size, max_train_images=max_images,
                      snapshot_every=snapshot_every, threads=threads, device=device, validate_every=0)
    return train(task, data[0] if len(data) == 1 else data, out, cfg, resume=exists_parted(out / CHECKPOINT),
                 show_progress=show_progress)


def _point(summary: dict, **fields) -> dict:
    s, n = summary["successes"], summary["trials"]
    return {**fields, "successes": s, "trials": n, "rate": s / n if n else 0.0, "ci95": list(wilson_interval(s, n))}


def study(policy: str, data: list[Path], out: Path, sizes: list[int], iterations: int, iteration_points: list[int],
          batch_size: int = 10, min_scenes: int = 200, threads: int = 0, device: str = "auto",
          model_opts: dict[str, str] | None = None, show_progress: bool = True, execution=None) -> dict:
    from bench.engine.selection import SelectConfig, run_on_validation, validation_config

    out.mkdir(parents=True, exist_ok=True)
    model_opts = model_opts or {}
    base, n_val = validation_config(policy, data[0], SelectConfig(min_scenes=min_scenes))
    doc: dict = {"policy": policy, "data": [str(d) for d in data], "iterations_at_each_size": iterations,
                 "batch_size": batch_size, "validation": {"objects": base.objects, "split": base.split,
                                                          "validation_objects": n_val, "poses": base.poses,
                                                          "robot": base.robot},
                 "model_options": model_opts, "by_size": [], "by_iterations": []}
    done = _finished_points(out, doc)
    for size in sizes:
        if ("size", size) in done:  # trained and scored in an earlier session: its weights need not be here
            doc["by_size"].append(done[("size", size)])
            continue
        folder = out / f"size_{size}"
        record = _train(policy, data, folder, epochs=_epochs_for(data, size, iterations, batch_size),
                        batch_size=batch_size, max_images=size, snapshot_every=0, threads=threads, device=device,
                        model_opts=model_opts, show_progress=show_progress)
        steps = record["epochs"] * max(1, record["split"]["train_images"] // batch_size)
        summary = run_on_validation(base, folder / "weights", folder / "validation", show_progress, execution)
        doc["by_size"].append(_point(summary, size=size, train_images=record["split"]["train_images"],
                                     train_objects=record["split"]["train_objects"], epochs=record["epochs"],
                                     iterations=steps, **_losses(record["history"], record["epochs"])))
        _write(out, doc)
    if iteration_points:
        folder = out / "iterations"
        n_images = _count_train_images(data)
        steps_per_epoch = max(1, n_images // batch_size)
        epochs = sorted({max(1, round(it / steps_per_epoch)) for it in iteration_points})
        if all(("epochs", e) in done for e in epochs):
            doc["by_iterations"] = [done[("epochs", e)] for e in epochs]
        else:
            every = math.gcd(*epochs)
            record = _train(policy, data, folder, epochs=epochs[-1], batch_size=batch_size, max_images=0,
                            snapshot_every=every, threads=threads, device=device, model_opts=model_opts,
                            show_progress=show_progress)
            n_images = record["split"]["train_images"]
            steps_per_epoch = max(1, n_images // batch_size)  # what the training did (the split's count chose the epochs)
            for e in epochs:
                if ("epochs", e) in done:
                    doc["by_iterations"].append(done[("epochs", e)])
                    continue
                weights = folder / "snapshots" / f"epoch_{e:03d}"
                summary = run_on_validation(base, weights, folder / "validation" / f"epoch_{e:03d}", show_progress,
                                            execution)
                doc["by_iterations"].append(_point(summary, epochs=e, iterations=e * steps_per_epoch,
                                                   train_images=n_images, **_losses(record["history"], e)))
                _write(out, doc)
    _write(out, doc)
    return doc


def _finished_points(out: Path, doc: dict) -> dict[tuple[str, int], dict]:
    """The points of an earlier `curve.json` in `out` made with the same study (policy, data, steps,
    batch, validation scenes, model options), by ("size", requested size) and ("epochs", epoch).
    The committed curve.json is what carries a long study across sessions: its trainings' weights and
    checkpoints are too large to commit, and a finished point needs neither again."""
    path = out / CURVE_FILE
    if not path.exists():
        return {}
    try:
        before = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise BenchError(f"{path}: not readable JSON ({exc}); remove it to start the study again") from None
    if any(before.get(k) != v for k, v in doc.items() if k not in ("by_size", "by_iterations")):
        return {}  # another study in the same folder: every point is made again
    points = {("size", p["size"]): p for p in before.get("by_size", []) if "size" in p}
    return points | {("epochs", p["epochs"]): p for p in before.get("by_iterations", [])}


def _losses(history: list[dict], epoch: int) -> dict:
    """The training loss of epoch `epoch`, and its validation loss where that epoch was validated:
    the loss still falling while the success stays flat says the objective is not what binds."""
    entry = next((h for h in history if h["epoch"] == epoch), {})
    return {k: entry[k] for k in ("train_loss", "val_loss") if k in entry}


def _count_train_images(data: list[Path]) -> int:
    from policies.training.data import read_splits

    return sum(len(read_splits(d)["object_wise"]["images"]["train"]) for d in data)


def _epochs_for(data: list[Path], size: int, iterations: int, batch_size: int) -> int:
    """Epochs for `iterations` optimiser steps on a subset of about `size` images (whole objects
    make it a few images more; the count is the subset's own, so the step count is close)."""
    available = _count_train_images(data)
    n = min(size, available)
    return max(1, math.ceil(iterations / max(1, n // batch_size)))


def _write(out: Path, doc: dict) -> None:
    # Points in ascending order whatever order they were made in (a study may run its largest size first).
    doc["by_size"].sort(key=lambda p: p["size"])
    doc["by_iterations"].sort(key=lambda p: p["epochs"])
    (out / CURVE_FILE).write_text(json.dumps(doc, indent=2) + "\n")
    (out / "curve.md").write_text(curve_table(doc))


def curve_table(doc: dict) -> str:
    """The two curves as markdown tables (the README's learning-curve rows)."""
    v = doc["validation"]
    lines = [f"Validation: {v['validation_objects']} `{v['objects']}` objects x {v['poses']} poses, {v['robot']}.", "",
             "| training images (objects) | iterations | training loss | validation loss | validation success |",
             "|---|---|---|---|---|"]
    for p in doc["by_size"]:
        lines.append(f"| {p['train_images']} ({p['train_objects']}) | {p['iterations']} | {_loss(p, 'train_loss')} | "
                     f"{_loss(p, 'val_loss')} | {format_rate(p['successes'], p['trials'], tuple(p['ci95']), label='')} |")
    lines += ["", "| iterations (epochs) | training images | training loss | validation loss | validation success |",
              "|---|---|---|---|---|"]
    for p in doc["by_iterations"]:
        lines.append(f"| {p['iterations']} ({p['epochs']}) | {p['train_images']} | {_loss(p, 'train_loss')} | "
                     f"{_loss(p, 'val_loss')} | {format_rate(p['successes'], p['trials'], tuple(p['ci95']), label='')} |")
    return "\n".join(lines) + "\n"


def _loss(point: dict, key: str) -> str:
    return f"{point[key]:.3f}" if key in point else "-"


def _ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise BenchError(f"expected comma-separated integers, got {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    from bench.policy import TRAINERS, parse_policy_options

    p = argparse.ArgumentParser(prog="python -m bench.measure.learning_curve", description=__doc__.split("\n")[0])
    p.add_argument("policy", choices=list(TRAINERS))
    p.add_argument("--data", action="append", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--sizes", default="", help="training-image counts, comma-separated (at --iterations steps each)")
    p.add_argument("--iterations", type=int, default=2000)
    p.add_argument("--iteration-points", default="", help="optimiser steps, comma-separated, on every training image")
    p.add_argument("--batch-size", type=int, default=10)
    p.add_argument("--min-scenes", type=int, default=200)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--model-opt", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--workers", type=int, default=0, help="validation runs' worker processes (0: in this process)")
    args = p.parse_args(argv)
    from bench.execution import ExecConfig

    try:
        doc = study(args.policy, [Path(d) for d in args.data], Path(args.out), _ints(args.sizes), args.iterations,
                    _ints(args.iteration_points), batch_size=args.batch_size, min_scenes=args.min_scenes,
                    threads=args.threads, device=args.device, model_opts=parse_policy_options(args.model_opt),
                    execution=ExecConfig(workers=args.workers))
    except BenchError as exc:
        print(f"error: {exc}")
        return 2
    print(curve_table(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

