"""The generated tables (bench.results.tables): one spec test per entry, and the depth tables on small runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.results.tables import TABLES


@pytest.mark.parametrize("name", sorted(TABLES))
def test_every_table_writes_markdown_without_its_runs(name: str, tmp_path: Path) -> None:
    out = TABLES[name](tmp_path)  # no runs at all: a table of dashes or a line naming what to run
    assert out.endswith("\n") and (out.startswith("| ") or out.startswith("(no "))


def _run(folder: Path, outcomes: list[bool], failure: str = "slipped") -> None:
    folder.mkdir(parents=True)
    rows = [{"object": f"o{k}", "pose": 0, "scene_seed": k, "success": ok, "reason": None if ok else failure}
            for k, ok in enumerate(outcomes)]
    (folder / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    failures = {failure: sum(not ok for ok in outcomes)} if not all(outcomes) else {}
    (folder / "summary.json").write_text(json.dumps({"successes": sum(outcomes), "trials": len(outcomes),
                                                     "failures": failures}))


def test_the_retrained_rows_pair_each_depth_with_the_shipped_weights(tmp_path: Path) -> None:
    depth = tmp_path / "depth"
    _run(depth / "ddnet_ycb_ur5_stereo", [True] * 2 + [False] * 10)
    _run(depth / "ddnet-mixed_ycb_ur5_stereo", [True] * 10 + [False] * 2)
    _run(depth / "ddnet-mixed_ycb_ur5_perfect", [True] * 12)  # no shipped run at this depth: no pair
    out = TABLES["depth-retrained"](tmp_path).splitlines()
    perfect, stereo = (next(r for r in out if f"| {d} |" in r) for d in ("perfect", "stereo"))
    assert "| `ddnet` | perfect | - | 12/12 = 100.0%" in perfect and perfect.endswith("| - | - |")
    assert "2/12 = 16.7%" in stereo and "10/12 = 83.3%" in stereo and "+66.7 pts" in stereo
    assert stereo.endswith("(0:8) |")  # 8 scenes only the retrained weights won, none only the shipped ones
    assert not any("ggcnn" in r for r in out)


def test_the_plane_table_reads_the_stereo_checks(tmp_path: Path) -> None:
    (tmp_path / "depth").mkdir()
    plane = {"profile": "graspbench", "distance_m": 0.5, "valid_share": 0.999, "rms_mm": 3.33, "mean_mm": -2.99,
             "plane_fit_rms_mm": 1.46, "law_rms_mm": 1.88, "subpixel_fit_px": 0.145}
    (tmp_path / "depth" / "stereo_checks.json").write_text(json.dumps({"planes": [plane], "scenes": []}))
    row = TABLES["stereo-planes"](tmp_path).splitlines()[2]
    assert row == "| graspbench | 0.5 m | 99.9% | 3.3 mm | -3.0 mm | 1.5 mm (0.29%) | 1.9 mm | 0.145 px |"


def _kept(folder: Path, label: str, outcomes: dict[str, list[bool]], shipped: dict[str, list[bool]] | None = None) -> None:
    """A `bench select --keep-runs` folder: the chosen weights' runs (and the shipped ones') by depth folder."""
    runs = {}
    for who, by_depth in (("chosen", outcomes), ("shipped", shipped or {})):
        for depth_folder, rows in by_depth.items():
            rel = f"{depth_folder}/set/{label if who == 'chosen' else 'shipped'}"
            _run(folder / rel, rows)
            runs.setdefault(who, []).append(rel)
    doc = {"chosen": label, "candidates": {label: {"successes": 0, "trials": 0, "runs": runs["chosen"]}}}
    if shipped:
        doc["shipped"] = {"runs": runs["shipped"]}
    (folder / "selection.json").write_text(json.dumps(doc))


def test_the_capacity_rows_read_the_kept_validation_runs_and_pair_the_goal(tmp_path: Path) -> None:
    large = tmp_path / "ddnet-large"
    weights = large / "ddnet-r18-weights"
    weights.mkdir(parents=True)
    (weights / "config.json").write_text(json.dumps({"model": {"backbone": "resnet18", "width": 48, "input_size": 224}}))
    (weights / "training.json").write_text(json.dumps({"train": {"depth": "mixed"}}))
    (tmp_path / "ddnet-capacity").mkdir()
    (tmp_path / "ddnet-capacity" / "capacity.json").write_text(json.dumps({"rows": [
        {"backbone": "resnet18", "input_size": 224, "width": 48, "parameters": 7266248, "x_shipped": 12.9}]}))
    _kept(large / "ddnet-r18-validation", "epoch_040",
          {"selection": [True] * 3 + [False], "selection-stereo": [True, False, False, False]},
          shipped={"selection": [True, False, False, False], "selection-stereo": [False] * 4})
    _run(large / "ddnet-r18_ycb_ur5", [True] * 9 + [False])
    (large / "plan_ddnet-r18_1threads.json").write_text(json.dumps({"median_ms": 61.2}))
    _run(tmp_path / "depth" / "centroid_ycb_ur5_perfect", [True] * 2 + [False] * 8)
    _run(tmp_path / "depth" / "ddnet_ycb_ur5_perfect", [True] * 5 + [False] * 5)
    rows = TABLES["ddnet-capacity-success"](tmp_path).splitlines()
    shipped, r18 = rows[2], rows[3]
    assert "| `ddnet (shipped)` |" in shipped and "| 1/4 = 25.0%" in shipped and "| 0/4 = 0.0%" in shipped
    assert r18.startswith("| `ddnet-r18` | resnet18, width 48 | 7.27 M (12.9x) | mixed depth | 3/4 = 75.0%")
    assert "| 1/4 = 25.0%" in r18 and "9/10 = 90.0%" in r18 and r18.endswith("| 61 ms (1 thr.) |")
    assert "| 2:0, p = 0.5 / 1:0, p = 1 |" in r18  # paired with the shipped weights' kept runs, set by set
    goal = [r for r in TABLES["ddnet-goal"](tmp_path).splitlines() if r.startswith("| `ddnet-r18`")]
    assert len(goal) == 1 and "| YCB, UR5 |" in goal[0]  # only the regimes it ran
    assert "+40.0 pts, p = 0.12 (4:0)" in goal[0] and goal[0].endswith("+70.0 pts, p = 0.016 (7:0) |")


def test_the_inputs_rows_pair_each_input_with_the_shipped_rgd_weights(tmp_path: Path) -> None:
    t = tmp_path / "ddnet-inputs"
    _kept(t / "ddnet-depth-validation", "epoch_050", {"selection": [True] * 3 + [False]},
          shipped={"selection": [True, False, False, False]})
    _run(t / "ddnet-rgd_ycb_ur5_plain", [True] * 8 + [False] * 2)
    _run(t / "ddnet-depth_ycb_ur5_plain", [True] * 6 + [False] * 4)
    _run(t / "ddnet-rgd_ycb_ur5_random", [True] * 3 + [False] * 7)
    _run(t / "ddnet-depth_ycb_ur5_random", [True] * 6 + [False] * 4)
    rows = {r.split(" | ")[0]: r for r in TABLES["ddnet-inputs"](tmp_path).splitlines()[2:]}
    rgd, depth, gd = rows["| `rgd`"], rows["| `depth`"], rows["| `gd`"]
    assert "| 1/4 = 25.0% (4.6-69.9) | - | 8/10 = 80.0%" in rgd  # the shipped weights' kept validation runs
    assert "| 3/4 = 75.0% (30.1-95.4) | 2:0, p = 0.5 | 6/10 = 60.0%" in depth
    assert "| -20.0 pts, p = 0.5 (0:2) |" in depth and depth.endswith("| +30.0 pts, p = 0.25 (3:0) | - |")
    assert gd == "| `gd` | grey level and height | - | - | - | - | - | - | - |"  # not measured: dashes


def test_the_readme_perf_summary_keeps_the_rows_with_a_target(tmp_path):
    (tmp_path / "perf").mkdir()
    (tmp_path / "perf" / "perf.md").write_text(
        "| measure | figure | target |\n|---|---|---|\n| physics limit | 258 trials/min | |\n"
        "| `bench run` | 217 trials/min = **84%** | >= 85% |\n| the same, 2 workers | 1.80x | >= 1.8x |\n")
    rows = TABLES["perf-targets"](tmp_path).splitlines()
    assert rows[:2] == ["| measure | figure | target |", "|---|---|---|"]
    assert [r.split(" | ")[0] for r in rows[2:]] == ["| `bench run`", "| the same, 2 workers"]


def test_the_large_curve_table_is_the_study_s_own_curve_md(tmp_path: Path) -> None:
    """The study writes results/curves/NAME/curve.md beside results/baselines: the table is that file."""
    assert "make curve-ddnet-large" in TABLES["ddnet-large-curve"](tmp_path / "baselines")
    written = tmp_path / "curves" / "ddnet-resnet18-w48" / "curve.md"
    written.parent.mkdir(parents=True)
    written.write_text("| training images (objects) | validation success |\n|---|---|\n| 574 (287) | 157/224 |\n")
    assert TABLES["ddnet-large-curve"](tmp_path / "baselines") == written.read_text()
