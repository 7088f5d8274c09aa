"""`bench train`: the seeded, resumable training loop shared by the learned policies.

A policy's training task (e.g. policies/ddnet/train.py) says how to build the model, turn
images into batches, compute the loss and score validation images; this loop does the rest:
object-wise split from splits.json, Adam, a progress bar (loss, validation figure, ETA), a
checkpoint after every epoch (written atomically, so a killed process loses at most the
epoch in progress) and `resume`. Epoch e shuffles and augments with the generator
(seed, e), so a resumed run follows the same sequence as an uninterrupted one; the record
lists every resume (when, at which epoch, on what device and commit).
The learning rate (learning_rate): constant by default (the DD-Net paper states only Adam at
2.5e-4); optionally a linear warm-up over `warmup_epochs`, then a cosine (or a x0.1 step at
half of `decay_epochs`) decay to `min_lr_fraction` of it at `decay_epochs`, after which it stays
there, so a run may be extended past its schedule without the rate jumping back up.
The exported weights are the final epoch's (TrainConfig.export; or the best-validated epoch's).
Every `snapshot_every` epochs the weights are also kept as OUT/snapshots/epoch_NNN, for
choosing among them by simulated success (`bench select`, bench.engine.selection).
"""

from __future__ import annotations

import copy
import io
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from tqdm import tqdm

from bench.errors import BenchError
from bench.provenance import git_commit, package_versions
from bench.storage import exists_parted, has_weights, read_parted, write_parted
from policies.training.data import TrainingImage, load_images, read_splits
from policies.training.weights import save_weights

CHECKPOINT = "checkpoint.pt"
SNAPSHOTS = "snapshots"


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 40
    batch_size: int = 10  # the DD-Net paper's
    lr: float = 2.5e-4  # the DD-Net paper's (Adam)
    seed: int = 0
    device: str = "auto"  # auto: CUDA when there is one, else CPU
    threads: int = 0  # torch CPU threads; 0: every core
    max_val_images: int = 0  # 0: the whole validation split
    split_kind: str = "object_wise"
    # Which weights are exported: the final epoch's (default), or the epoch with the best
    # validation score. A validation split of a few dozen images gives a noisy score, and
    # the best of 80 noisy scores is often an early, undertrained epoch.
    export: str = "final"  # final | best
    warmup_epochs: float = 0.0  # linear warm-up from lr/100 (module docstring)
    decay: str = "none"  # none | cosine | step
    decay_epochs: int = 0  # where the decay ends (0: no decay)
    min_lr_fraction: float = 0.01
    snapshot_every: int = 0  # keep OUT/snapshots/epoch_NNN every this many epochs (0: none)
    max_train_images: int = 0  # 0: every training image; else about this many, whole objects (subset_by_object)
    # Validate (loss and rectangle metric) every this many epochs (0: never before the last),
    # and always after the last. It costs a forward pass and a decode per validation image: on a small training subset
    # more than the epoch's training (a learning curve's smallest size, 7 steps an epoch).
    validate_every: int = 1
    # Which depth images it trains and validates on (bench.data.jacquard): perfect, stereo, or mixed
    # (half the images each, by a hash of their key).
    depth: str = "perfect"

    def __post_init__(self) -> None:
        if self.depth not in ("perfect", "stereo", "mixed"):
            raise BenchError(f"depth must be perfect, stereo or mixed, not {self.depth!r}")
        if self.decay not in DECAYS:
            raise BenchError(f"decay must be one of {', '.join(DECAYS)}, not {self.decay!r}")
        if self.decay != "none" and self.decay_epochs <= self.warmup_epochs:
            raise BenchError(f"decay {self.decay} needs decay_epochs beyond the warm-up ({self.warmup_epochs})")


DECAYS = ("none", "cosine", "step")


def learning_rate(cfg: TrainConfig, progress: float) -> float:
    """The rate after `progress` epochs (fractional: steps / steps per epoch)."""
    if progress < cfg.warmup_epochs:
        return cfg.lr * (0.01 + 0.99 * progress / cfg.warmup_epochs)
    if cfg.decay == "none":
        return cfg.lr
    floor = cfg.lr * cfg.min_lr_fraction
    t = min(1.0, (progress - cfg.warmup_epochs) / (cfg.decay_epochs - cfg.warmup_epochs))
    if cfg.decay == "cosine":
        return floor + (cfg.lr - floor) * 0.5 * (1 + math.cos(math.pi * t))
    return cfg.lr if t < 0.5 else (cfg.lr * 0.1 if t < 1.0 else floor)  # step


class TrainTask(Protocol):
    name: str

    def config(self) -> dict: ...  # what config.json records: enough to rebuild the model and decode

    def build_model(self) -> torch.nn.Module: ...

    def batch(self, images: list[TrainingImage], rng: np.random.Generator | None) -> tuple[torch.Tensor, dict]: ...

    def loss(self, out: dict, targets: dict) -> tuple[torch.Tensor, dict[str, float]]: ...

    def validate(self, model: torch.nn.Module, images: list[TrainingImage], device: torch.device) -> dict[str, float]: ...


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _to(targets: dict, device: torch.device) -> dict:
    return {k: v.to(device) for k, v in targets.items()}


def dataset_record(data: Path) -> dict:
    """What made the data: the dataset.json of `bench dataset` (config, seed, commit) and the
    command that reproduces it."""
    path = data / "dataset.json"
    if not path.is_file():
        return {"path": str(data), "note": "no dataset.json (not made by `bench dataset`)"}
    made = json.loads(path.read_text())
    c = made.get("config", {})
    cmd = (f"bench dataset --objects {c.get('objects')} --scenes-per-object {c.get('scenes_per_object')} "
           f"--candidates {c.get('sampler', {}).get('candidates')} --seed {c.get('seed')}"
           + (f" --limit {c['limit']}" if c.get("limit") else "") + (f" --units {c['units']}" if c.get("units") else "")
           + f" --out {data}")
    return {"path": str(data), "command": cmd, "seed": c.get("seed"), "git_commit": made.get("git_commit"),
            "config": c}


# Settings that choose how a run executes or how long, not what an epoch computes: a run may
# be resumed on another machine or device, with other threads, and extended or cut short.
_EXECUTION = ("epochs", "threads", "device", "export", "snapshot_every", "validate_every")


def _what_counts(identity: dict) -> dict:
    # A checkpoint made before a setting existed ran with its default; one that recorded its
    # data by a relative path meant it from the working folder.
    train = {**asdict(TrainConfig()), **identity.get("train", {})}
    data = identity.get("data")
    data = [str(Path(d).resolve()) for d in data] if isinstance(data, list) else str(Path(str(data)).resolve())
    return {**identity, "train": {k: v for k, v in train.items() if k not in _EXECUTION}, "data": data}


def _tagged(images: list[TrainingImage], folder: Path, n_sets: int) -> list[TrainingImage]:
    """With several data sets, object ids are prefixed with their set's folder name, so two
    sets' objects never merge in the counts and subsets."""
    if n_sets == 1:
        return images
    for im in images:
        im.object_id = f"{folder.name}/{im.object_id}"
        im.key = f"{folder.name}/{im.key}"
    return images


def subset_by_object(images: list[TrainingImage], n: int, seed: int) -> list[TrainingImage]:
    """About `n` training images, whole objects at a time in a seeded order (a learning curve's
    smaller sizes are object subsets of the larger: the same seed gives nested subsets)."""
    objects = sorted({im.object_id for im in images})
    order = [objects[i] for i in np.random.default_rng([seed, 0x5B5E7]).permutation(len(objects))]
    by_object: dict[str, list[TrainingImage]] = {}
    for im in images:
        by_object.setdefault(im.object_id, []).append(im)
    chosen: list[TrainingImage] = []
    for oid in order:
        if len(chosen) >= n:
            break
        chosen += by_object[oid]
    return chosen


def _atomic_save(obj: Any, path: Path) -> None:
    """torch.save, atomically, as one file or, above 19 MiB, as `path.parts/` (bench.storage),
    so that a long run's checkpoint can be committed and resumed on another machine."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    write_parted(buffer.getvalue(), path)


def _load_checkpoint(path: Path, device: Any) -> dict:
    return torch.load(io.BytesIO(read_parted(path)), map_location=device, weights_only=False)


def train(task: TrainTask, data: Path | list[Path], out: Path, cfg: TrainConfig, resume: bool = False,
          show_progress: bool = True, images: dict[str, list[TrainingImage]] | None = None,
          on_epoch_end: Callable[[int], None] | None = None) -> dict:
    """Train (or resume) into `out`: checkpoint.pt every epoch, weights/ at the end. `data`:
    one data set, or several, each split by its own splits.json (their union is trained on).
    Returns the training record (also written as weights/training.json)."""
    folders = [Path(d) for d in data] if isinstance(data, (list, tuple)) else [Path(data)]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # The data by absolute path: a run resumed from another working folder, or with the path
    # written another way, still matches its checkpoint.
    paths = [str(f.resolve()) for f in folders]
    identity = {"task": task.name, "task_config": task.config(), "train": asdict(cfg),
                "data": paths[0] if len(paths) == 1 else paths}
    identity = json.loads(json.dumps(identity))
    ckpt_path = out / CHECKPOINT
    if exists_parted(ckpt_path) and not resume:
        raise BenchError(f"{out}: holds a checkpoint already; pass --resume to continue it or use a new --out")
    if resume and not exists_parted(ckpt_path) and has_weights(out / "weights"):
        # A finished run whose checkpoint was dropped (its snapshots and weights kept): resuming would train
        # again from epoch 1 over the finished weights.
        raise BenchError(f"{out}: a finished run without its checkpoint ({CHECKPOINT}); nothing to resume: "
                         "use a new --out to train again")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = pick_device(cfg.device)
    all_splits = [read_splits(f, cfg.seed) for f in folders]
    splits = all_splits[0]
    if images is None:
        images = {name: [im for f, sp in zip(folders, all_splits)
                         for im in _tagged(load_images(f, name, sp, cfg.split_kind, show_progress, cfg.depth), f, len(folders))]
                  for name in ("train", "val")}
    train_set, val_set = images["train"], images["val"]
    if cfg.max_train_images:
        train_set = subset_by_object(train_set, cfg.max_train_images, cfg.seed)
    if cfg.max_val_images:
        val_set = val_set[: cfg.max_val_images]
    torch.manual_seed(cfg.seed)
    model = task.build_model().to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    # The code that trains is the code at the start (a resumed run keeps its first commit).
    state = {"epoch": 0, "history": [], "best": None, "best_state": None, "wall_s": 0.0, "git_commit": git_commit(),
             "resumes": []}
    if resume and exists_parted(ckpt_path):
        ck = _load_checkpoint(ckpt_path, device)
        if _what_counts(ck["identity"]) != _what_counts(identity):
            raise BenchError(f"{ckpt_path}: was made with another config; use a new --out")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        state = ck["state"]
        state.setdefault("resumes", []).append(
            {"at_epoch": state["epoch"], "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
             "git_commit": git_commit(), "device": str(device), "threads": torch.get_num_threads()})
    steps_per_epoch = max(1, len(train_set) // cfg.batch_size)
    bar = tqdm(total=cfg.epochs * steps_per_epoch, initial=state["epoch"] * steps_per_epoch,
               desc=f"train {task.name}", unit="step", file=sys.stderr, disable=not show_progress)
    for epoch in range(state["epoch"], cfg.epochs):
        t0 = time.perf_counter()
        rng = np.random.default_rng([cfg.seed, epoch])
        order = rng.permutation(len(train_set))
        model.train()
        losses = []
        for step in range(steps_per_epoch):
            chosen = [train_set[i] for i in order[step * cfg.batch_size:(step + 1) * cfg.batch_size]]
            x, targets = task.batch(chosen, rng)
            if not len(x):  # e.g. images without labelled candidates
                bar.update(1)
                continue
            targets = _to(targets, device)
            for group in opt.param_groups:
                group["lr"] = learning_rate(cfg, epoch + step / steps_per_epoch)
            pred = task.forward(model, x.to(device), targets) if hasattr(task, "forward") else model(x.to(device))
            loss, _ = task.loss(pred, targets)
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
            bar.set_postfix(epoch=epoch + 1, loss=f"{np.mean(losses[-20:]):.3f}",
                            val=f"{state['best']['score']:.3f}" if state["best"] else "-")
            bar.update(1)
        model.eval()
        entry = {"epoch": epoch + 1, "train_loss": round(float(np.mean(losses)), 5)}
        validating = epoch + 1 == cfg.epochs or (cfg.validate_every > 0 and (epoch + 1) % cfg.validate_every == 0)
        if validating:
            with torch.no_grad():
                figures = task.validate(model, val_set, device)
            entry.update({k: round(float(v), 5) for k, v in figures.items()})
        state["history"].append(entry)
        if validating and (state["best"] is None or figures["score"] > state["best"]["score"]):
            state["best"] = entry
            state["best_state"] = copy.deepcopy({k: v.cpu() for k, v in model.state_dict().items()})
        state["epoch"] = epoch + 1
        state["wall_s"] += time.perf_counter() - t0
        if cfg.snapshot_every and (epoch + 1) % cfg.snapshot_every == 0:
            save_weights(out / SNAPSHOTS / f"epoch_{epoch + 1:03d}", model, task.config(),
                         {"epoch": epoch + 1, "validation": entry, "train": asdict(cfg)})
        _atomic_save({"identity": identity, "model": model.state_dict(), "optimizer": opt.state_dict(),
                      "state": state}, ckpt_path)
        tqdm.write(f"epoch {epoch + 1}/{cfg.epochs}: " + json.dumps(entry), file=sys.stderr)
        if on_epoch_end is not None:
            on_epoch_end(epoch + 1)
    bar.close()
    if state["best_state"] is None:
        raise BenchError(f"{out}: no epoch finished, nothing to export")
    if cfg.export not in ("final", "best"):
        raise BenchError(f"export must be final or best, not {cfg.export!r}")
    export = task.build_model()
    export.load_state_dict(state["best_state"] if cfg.export == "best" else
                           {k: v.cpu() for k, v in model.state_dict().items()})
    exported_epoch = state["best"]["epoch"] if cfg.export == "best" else state["epoch"]
    parts = [dataset_record(f) for f in folders]
    dataset = parts[0] if len(parts) == 1 else {"command": "; ".join(str(p.get("command")) for p in parts),
                                                 "parts": parts}
    record = {"policy": task.name, "dataset": dataset,
              "split": {"kind": cfg.split_kind, "seed": splits.get("seed"), "train_images": len(train_set),
                        "val_images": len(val_set),
                        "train_objects": len({i.object_id for i in train_set}),
                        "val_objects": len({i.object_id for i in val_set})},
              "train": {**asdict(cfg), "epochs": state["epoch"]}, "epochs": state["epoch"], "best_epoch": state["best"]["epoch"],
              "exported_epoch": exported_epoch,
              "final_validation": state["history"][-1], "best_validation": state["best"],
              "history": state["history"], "wall_time_s": round(state["wall_s"], 1),
              "resumes": state.get("resumes", []),
              "device": str(device), "threads": torch.get_num_threads(),
              "git_commit": state.get("git_commit", git_commit()), "versions": package_versions()}
    save_weights(out / "weights", export, task.config(), record)
    return record
