"""Object-wise and image-wise splits, seeded and written beside the data.

4:1 as in the DD-Net paper: 20% of the objects (or images) are test; 10% of the rest is
validation. In the object-wise split no object has images on both sides.

A data set extended in place (more objects or more scenes per object) keeps its split: the
objects and images of the earlier splits.json stay on their sides, new images of an earlier
object join it, and only the new objects (and, image-wise, new images) are split, by the same
rule among themselves. Otherwise a network trained on the smaller set would meet its own
training objects in the larger set's test split.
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


SIDES = ("train", "val", "test")


def _sides(ids: list[str], seed: int, earlier: dict[str, list[str]] | None) -> dict[str, list[str]]:
    """split_ids of the ids the earlier split (side -> ids) does not place; the earlier ones keep their side."""
    placed = {i: name for name in SIDES for i in (earlier or {}).get(name, [])}
    new = split_ids([i for i in ids if i not in placed], seed) if any(i not in placed for i in ids) else {}
    present = set(ids)
    return {name: sorted({i for i, n in placed.items() if n == name and i in present} | set(new.get(name, [])))
            for name in SIDES}


def make_splits(images: list[tuple[str, str]], seed: int, earlier: dict | None = None) -> dict:
    """`images` are (object_id, image_id) pairs; `earlier`: the splits.json of the data set
    this one extends (module docstring), or None."""
    if earlier is not None and earlier.get("seed", seed) != seed:
        raise BenchError(f"the data set's splits.json was made with seed {earlier.get('seed')}, not {seed}")
    ow, iw = (earlier or {}).get("object_wise", {}), (earlier or {}).get("image_wise", {})
    by_object = _sides([o for o, _ in images], seed, ow.get("objects"))
    side = {o: name for name, objs in by_object.items() for o in objs}
    object_wise = {name: sorted(i for o, i in images if side[o] == name) for name in SIDES}
    return {
        "seed": seed,
        "ratio": "train+val : test = 4 : 1; val = 10% of train+val",
        "object_wise": {"objects": by_object, "images": object_wise},
        "image_wise": {"images": _sides([i for _, i in images], seed + 1, iw.get("images"))},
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
