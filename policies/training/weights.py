"""Shipped weights: `model.safetensors` + `config.json` (what builds the model and how it
decodes) + `training.json` (what produced them), in one folder. Loading needs no network."""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from bench.errors import BenchError

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
RECORD_FILE = "training.json"


def save_weights(folder: Path, model: torch.nn.Module, config: dict, record: dict | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    save_file(state, str(folder / WEIGHTS_FILE))
    (folder / CONFIG_FILE).write_text(json.dumps(config, indent=2) + "\n")
    if record is not None:
        (folder / RECORD_FILE).write_text(json.dumps(record, indent=2) + "\n")


def weights_folder(weights: str, shipped: Path, name: str, hint: str = "") -> Path:
    """The folder a learned policy loads: `weights` if given, else its shipped one, which
    must exist (a one-line error that says how to make it)."""
    folder = Path(weights) if weights else Path(shipped)
    if not weights and not (folder / WEIGHTS_FILE).is_file():
        raise BenchError(f"{folder}: no shipped {name} weights; train them with `bench train {name} --data DIR`{hint}")
    return folder


def weights_info(folder: Path) -> dict:
    """What summary.json records of the weights that planned: their folder and hash."""
    import hashlib

    return {"weights": str(folder), "sha256": hashlib.sha256((folder / WEIGHTS_FILE).read_bytes()).hexdigest()}


def read_config(folder: Path) -> dict:
    path = folder / CONFIG_FILE
    if not path.is_file():
        raise BenchError(f"{folder}: no {CONFIG_FILE} (not a weights folder? train one with `bench train`)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        raise BenchError(f"{path}: not valid JSON") from None


def load_state(folder: Path, model: torch.nn.Module) -> None:
    path = folder / WEIGHTS_FILE
    if not path.is_file():
        raise BenchError(f"{folder}: no {WEIGHTS_FILE}")
    try:
        state = load_file(str(path))
    except Exception as exc:  # safetensors raises its own error types for damaged files
        raise BenchError(f"{path}: cannot read weights ({exc})") from None
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise BenchError(f"{path}: weights do not fit the model of {CONFIG_FILE} ({str(exc).splitlines()[0]})") from None
