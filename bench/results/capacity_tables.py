"""DD-Net's capacity against its success (README, "What limits DD-Net"), written from committed files:
each network's parameters (ROOT/ddnet-capacity/capacity.json, `make perf-ddnet-capacity`), its validation
runs kept by `bench select --keep-runs` (the same scenes for every network), and its benchmark runs; the
larger networks (`make train-ddnet-large`, then `make ddnet-large-results`: ROOT/ddnet-large/NAME-weights,
NAME-validation, NAME_REGIME) against the shipped weights and the rivals the issue names, paired."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from bench.results.cells import kept_runs, pair_cell, rate_cell, summary_or_none, validation_cell, validation_pair
from bench.results.runs import SHIPPED_LABEL

LARGE = "ddnet-large"
REGIMES = ("ycb_ur5", "ycb_ur5_stereo", "ycb_floating", "random-test_ur5")
REGIME_NAMES = {"ycb_ur5": "YCB, UR5", "ycb_ur5_stereo": "YCB, UR5, stereo depth", "ycb_floating": "YCB, floating",
                "random-test_ur5": "test split, UR5"}
# The UR5 YCB runs of depth/ (made on one machine with the stereo ones) rather than the top-level baselines: a mesh
# built on another machine moves a few scenes (7 of 387 discordant between the two shipped DD-Net runs).
SHIPPED_RUNS = {"ycb_ur5": "depth/ddnet_ycb_ur5_perfect", "ycb_ur5_stereo": "depth/ddnet_ycb_ur5_stereo",
                "ycb_floating": "ddnet_ycb_floating", "random-test_ur5": "ddnet_random-test_ur5"}
MIXED_RUNS = {"ycb_ur5": "depth/ddnet-mixed_ycb_ur5_perfect", "ycb_ur5_stereo": "depth/ddnet-mixed_ycb_ur5_stereo"}
# The goal: above the centroid on YCB (both robots), above the Dex-Net-like policy on the test split.
RIVALS = {"ycb_ur5": "depth/centroid_ycb_ur5_perfect", "ycb_floating": "centroid_ycb_floating",
          "random-test_ur5": "dexnet_random-test_ur5", "ycb_ur5_stereo": "depth/centroid_ycb_ur5_stereo"}


@dataclass
class Network:
    name: str
    model: dict  # config.json's "model"
    depth: str  # what it trained on: perfect or mixed
    validation: dict[str, list[Path]] = field(default_factory=dict)  # depth -> its kept validation runs
    runs: dict[str, Path] = field(default_factory=dict)  # regime -> run folder
    larger: bool = False  # one of make train-ddnet-large's networks
    latency: dict[int, Path] = field(default_factory=dict)  # threads -> a plan_latency file


def _model(weights: Path) -> dict:
    return json.loads((weights / "config.json").read_text())["model"]


def _trained_depth(weights: Path) -> str:
    record = weights / "training.json"
    train = json.loads(record.read_text()).get("train", {}) if record.is_file() else {}
    return train.get("depth", "perfect")


def networks(root: Path, shipped_model: dict | None = None) -> list[Network]:
    """The shipped network, the one retrained on mixed depth, and every larger one, with what was measured."""
    large = sorted(p for p in (root / LARGE).glob("*-weights") if (p / "config.json").is_file())
    kept_shipped: dict[str, list[Path]] = {}
    for w in large:
        kept_shipped = kept_shipped or kept_runs(root / LARGE / w.name.replace("-weights", "-validation"), SHIPPED_LABEL)
    found = [Network("ddnet (shipped)", shipped_model or {}, "perfect", kept_shipped,
                     {k: root / v for k, v in SHIPPED_RUNS.items()}, latency={2: root / "plan_ddnet.json"})]
    mixed = root / "depth" / "ddnet-mixed-weights"
    if (mixed / "config.json").is_file():
        found.append(Network("ddnet-mixed", _model(mixed), _trained_depth(mixed),
                             kept_runs(root / "depth" / "ddnet-mixed-validation"),
                             {k: root / v for k, v in MIXED_RUNS.items()}))
    for w in large:
        name = w.name.removesuffix("-weights")
        found.append(Network(name, _model(w), _trained_depth(w), kept_runs(root / LARGE / f"{name}-validation"),
                             {k: root / LARGE / f"{name}_{k}" for k in REGIMES}, larger=True,
                             latency={t: root / LARGE / f"plan_{name}_{t}threads.json" for t in (1, 2)}))
    return found


def _parameters(root: Path, model: dict) -> str:
    path = root / "ddnet-capacity" / "capacity.json"
    if not path.is_file():
        return "-"
    for row in json.loads(path.read_text())["rows"]:
        if row["backbone"] == model.get("backbone", "hourglass") and row["input_size"] == model.get("input_size", 224) \
                and (row["width"] or 0) == (model.get("width") or 0):
            return f"{row['parameters'] / 1e6:.2f} M ({row['x_shipped']:g}x)"
    return "-"


def _latency_cell(net: Network) -> str:
    """Median planning time (ms) at each thread count measured (`python -m bench.measure.plan_latency`)."""
    found = [(t, json.loads(p.read_text())["median_ms"]) for t, p in sorted(net.latency.items()) if p.is_file()]
    return " / ".join(f"{ms:.0f} ms ({t} thr.)" for t, ms in found) or "-"


def _shipped_model(root: Path) -> dict:
    """The shipped network's shape: capacity.json's row at 1x (make perf-ddnet-capacity times it first)."""
    path = root / "ddnet-capacity" / "capacity.json"
    rows = json.loads(path.read_text())["rows"] if path.is_file() else []
    row = next((r for r in rows if r["x_shipped"] == 1.0), None)
    return {} if row is None else {"backbone": row["backbone"], "input_size": row["input_size"], "width": row["width"]}


def capacity_success_table(root: Path) -> str:
    """Parameters against success: every DD-Net on the validation scenes of both training sets (each depth) and
    on the benchmark's regimes."""
    columns = ["network", "backbone", "parameters", "trained on", "validation, perfect depth", "validation, stereo depth",
               "validation vs shipped, perfect / stereo (this-only:shipped-only)",
               "validation vs `ddnet-mixed`, both depths", *(REGIME_NAMES[k] for k in REGIMES), "planning, median"]
    rows = ["| " + " | ".join(columns) + " |", "|---" * len(columns) + "|"]
    nets = networks(root, _shipped_model(root))
    mixed = next((n for n in nets if n.name == "ddnet-mixed"), None)
    for net in nets:
        backbone = net.model.get("backbone", "hourglass") + (f", width {net.model['width']}" if net.model.get("width") else "")
        cells = [validation_cell(net.validation.get(d, [])) for d in ("perfect", "stereo")]
        cells.append("-" if net is nets[0] else " / ".join(
            validation_pair(net.validation.get(d, []), nets[0].validation.get(d, [])) for d in ("perfect", "stereo")))
        cells.append("-" if not net.larger or mixed is None else validation_pair(
            [r for runs in net.validation.values() for r in runs], [r for runs in mixed.validation.values() for r in runs]))
        cells += [rate_cell(summary_or_none(net.runs[k])) if k in net.runs else "-" for k in REGIMES]
        cells.append(_latency_cell(net))
        rows.append(f"| `{net.name}` | {backbone} | {_parameters(root, net.model)} | {net.depth} depth | "
                    + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def goal_table(root: Path) -> str:
    """Each larger network against the shipped weights and against the issue's rival in each regime, on the same
    scenes (exact McNemar; the larger network's only successes first)."""
    rows = ["| network | regime | its rate | vs the shipped weights | rival | rival's rate | vs the rival |",
            "|---|---|---|---|---|---|---|"]
    for net in (n for n in networks(root) if n.larger):
        for k in REGIMES:
            run = net.runs[k]
            if summary_or_none(run) is None:
                continue
            rival = root / RIVALS[k]
            rows.append(f"| `{net.name}` | {REGIME_NAMES[k]} | {rate_cell(summary_or_none(run))} | "
                        f"{pair_cell(run, root / SHIPPED_RUNS[k])} | `{Path(RIVALS[k]).name.split('_')[0]}` | "
                        f"{rate_cell(summary_or_none(rival))} | {pair_cell(run, rival)} |")
    return "\n".join(rows) + "\n"
