"""Object-wise and image-wise splits, seeded and written beside the data.

4:1 as in the DD-Net paper: 20% of the objects (or images) are test; 10% of the rest is
validation. In the object-wise split no object has images on both sides.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.errors import BenchError
from bench.results.runs import read_json


def split_ids(ids: list[str], seed: int, test_fraction: float = 0.2, val_fraction: float = 0.1) -> dict[str, list[str]]:
    ordered = sorted(set(ids))
    rng = np.random.default_rng(seed)
    perm = [ordered[i] for i in rng.permutation(len(ordered))]
    n_test = int(round(len(perm) * test_fraction))
    if len(perm) >= 2:
        n_test = min(max(n_test, 1), len(perm) - 1)
    rest = perm[n_test:]
    n_val = int(round(len(rest) * val_fraction))
    return {"train": sorted(rest[n_val:]), "val": sorted(rest[:n_val]), "test": sorted(perm[:n_test])}


def make_splits(images: list[tuple[str, str]], seed: int) -> dict:
    """`images` are (object_id, image_id) pairs."""
    by_object = split_ids([o for o, _ in images], seed)
    side = {o: name for name, objs in by_object.items() for o in objs}
    object_wise = {name: sorted(i for o, i in images if side[o] == name) for name in by_object}
    return {
        "seed": seed,
        "ratio": "train+val : test = 4 : 1; val = 10% of train+val",
        "object_wise": {"objects": by_object, "images": object_wise},
        "image_wise": {"images": split_ids([i for _, i in images], seed + 1)},
    }


SPLITS_FILE = "splits.json"


def read_splits(folder: Path) -> dict:
    """`folder/splits.json`; BenchError naming the file when it is missing or not JSON."""
    path = Path(folder) / SPLITS_FILE
    if not path.is_file():
        raise BenchError(f"{folder}: no {SPLITS_FILE}")
    return read_json(path)


def split_members(splits: dict, kind: str, what: str, name: str, source: Path) -> set[str]:
    """The ids in splits[kind][what][name] (kind object_wise or image_wise; what objects or
    images; name train, val or test); BenchError naming `source` when there is no such split."""
    try:
        return set(splits[kind][what][name])
    except (KeyError, TypeError):
        raise BenchError(f"{source}: has no {kind} split '{name}'") from None
