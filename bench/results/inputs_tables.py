"""DD-Net's inputs (README, "What limits DD-Net"; `make train-ddnet-inputs`, then `make ddnet-inputs-results`):
the shipped colour-and-height network (`rgd`) against the same network and schedule trained on height alone
(`depth`) and on grey level and height (`gd`), from the files under ROOT/ddnet-inputs: each network's validation
runs kept by `bench select --keep-runs` (with the shipped weights' on the same scenes), YCB on the UR5 with plain
and random looks, and the Jacquard samples' rectangle metric."""

from __future__ import annotations

from pathlib import Path

from bench.results.cells import kept_runs, pair_cell, rate_cell, summary_or_none, validation_cell, validation_pair
from bench.results.runs import SHIPPED_LABEL

INPUTS = "ddnet-inputs"
SHIPPED_MODE = "rgd"
MODES = {"rgd": "colour and height (shipped)", "depth": "height only", "gd": "grey level and height"}
LOOKS = ("plain", "random")


def _validation(root: Path, mode: str) -> list[Path]:
    """A network's kept validation runs (perfect depth); the shipped weights' from either other network's folder."""
    if mode != SHIPPED_MODE:
        return kept_runs(root / INPUTS / f"ddnet-{mode}-validation").get("perfect", [])
    for other in MODES:
        runs = kept_runs(root / INPUTS / f"ddnet-{other}-validation", SHIPPED_LABEL).get("perfect", [])
        if runs:
            return runs
    return []


def inputs_table(root: Path) -> str:
    """Each input against the shipped one on the same scenes (exact McNemar: this input's only successes first)."""
    t = root / INPUTS
    rows = ["| input | the network sees | validation scenes | vs rgd there | YCB, UR5, plain looks | vs rgd | "
            "YCB, UR5, random looks | vs rgd | Jacquard samples, rectangle metric |", "|---" * 9 + "|"]
    shipped_val = _validation(root, SHIPPED_MODE)
    for mode, sees in MODES.items():
        val = _validation(root, mode)
        cells = [validation_cell(val), "-" if mode == SHIPPED_MODE else validation_pair(val, shipped_val)]
        for look in LOOKS:
            run = t / f"ddnet-{mode}_ycb_ur5_{look}"
            cells += [rate_cell(summary_or_none(run)),
                      "-" if mode == SHIPPED_MODE else pair_cell(run, t / f"ddnet-{SHIPPED_MODE}_ycb_ur5_{look}")]
        cells.append(rate_cell(summary_or_none(t / f"rect_ddnet-{mode}_jacquard-samples")))
        rows.append(f"| `{mode}` | {sees} | " + " | ".join(cells) + " |")
    centroid = rate_cell(summary_or_none(t / "centroid_ycb_ur5_random"))
    rows.append(f"| `centroid`, for scale | the mask | - | - | {rate_cell(summary_or_none(root / 'centroid_ycb_ur5'))} "
                f"| - | {centroid} | - | - |")
    return "\n".join(rows) + "\n"
