"""Whether a data set's images show their object whole: an object cut by the image border, or
out of view, teaches a detector little (a box larger than the view, a can that rolled away).

    python -m bench.data.framing DATA_DIR     # per object kind (the id before its last `_`)

`bench dataset` records the counts in dataset.json (`framing`) and warns when many are cut.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np

from bench.data.scenes import image_records

FRAMINGS = ("whole", "cut", "out_of_view")
WARN_FRACTION = 0.1  # bench dataset warns when more than this share of images is not whole


def mask_framing(mask: np.ndarray) -> str:
    """whole, cut (the mask touches the image border) or out_of_view (an empty mask)."""
    m = np.asarray(mask) > 0
    if not m.any():
        return "out_of_view"
    return "cut" if m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any() else "whole"


def tally(framings: Iterable[tuple[str, str]]) -> dict[str, dict[str, int]]:
    """(object id, framing) pairs counted in all and per object kind (the id before its last `_`)."""
    total: Counter = Counter()
    kinds: dict[str, Counter] = {}
    for object_id, f in framings:
        total[f] += 1
        kinds.setdefault(object_id.rsplit("_", 1)[0] if "_" in object_id else "all", Counter())[f] += 1
    return {"all": _counts(total), "by_kind": {k: _counts(c) for k, c in sorted(kinds.items())}}


def data_framing(folder: Path, records: list[dict]) -> dict[str, dict[str, int]]:
    """The framing of every record's mask, tallied."""
    def framings():
        for r in records:
            mask = cv2.imread(str(Path(folder) / r["folder"] / f"{r['image']}_mask.png"), cv2.IMREAD_GRAYSCALE)
            if mask is not None:
                yield r["object"], mask_framing(mask)

    return tally(framings())


def _counts(c: Counter) -> dict[str, int]:
    return {name: c.get(name, 0) for name in FRAMINGS}


def framing_warning(folder: Path, counts: dict[str, int]) -> str | None:
    n = sum(counts.values())
    bad = counts.get("cut", 0) + counts.get("out_of_view", 0)
    if not n or bad / n <= WARN_FRACTION:
        return None
    return (f"{folder}: {bad} of {n} images show the object cut by the image border ({counts.get('cut', 0)}) or out "
            f"of view ({counts.get('out_of_view', 0)}): the objects are large for the camera; a smaller sizing "
            "(--units graspable) or a wider camera (--camera jacquard) frames them")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.data.framing", description=__doc__.split("\n")[0])
    p.add_argument("data")
    args = p.parse_args(argv)
    folder = Path(args.data)
    doc = data_framing(folder, image_records(folder))
    print(json.dumps(doc, indent=1))
    warning = framing_warning(folder, doc["all"])
    if warning:
        print(warning, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
