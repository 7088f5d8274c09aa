"""The graded family (graded-pool) and the graded grid (graded-eval, graded-train)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.errors import BenchError, MeshError
from bench.objects.asset import build_object
from bench.objects.complexity import shape_complexity
from bench.objects.graded_family import LEVELS, POOL_PER_LEVEL, graded_ids, graded_pieces
from bench.objects.graded_grid import MEASURES_FILE, build_grid, grid_ids, parse_cell, read_measures, write_measures
from bench.objects.sets import ObjectSpec, resolve_set


def test_the_pool_holds_every_level_and_its_shapes_are_a_function_of_the_id():
    ids = graded_ids()
    assert len(ids) == LEVELS * POOL_PER_LEVEL and len(set(ids)) == len(ids)
    a, b = graded_pieces("graded_3_004"), graded_pieces("graded_3_004")
    assert all(np.array_equal(p.vertices, q.vertices) for p, q in zip(a, b))
    assert not np.array_equal(graded_pieces("graded_3_005")[0].vertices, a[0].vertices)


def test_every_pool_piece_is_a_watertight_solid_and_each_level_adds_a_feature():
    for oid in graded_ids():
        pieces = graded_pieces(oid)
        assert all(p.is_watertight and p.volume > 0 for p in pieces), oid
    # a level-0 object is one body; a level-6 one has six features on it
    assert len(graded_pieces("graded_0_000")) == 1
    assert all(len(graded_pieces(f"graded_6_{i:03d}")) >= 7 for i in range(5))


def test_pool_objects_are_sized_so_that_their_middle_extent_fits_the_gripper():
    for oid in ("graded_0_001", "graded_4_002", "graded_6_003"):
        obj = build_object(ObjectSpec("graded-pool", oid, f"graded:{oid}", units="graspable"))
        small, middle, longest = np.sort(obj.mesh.extents)
        assert 0.08 - 1e-9 <= longest <= 0.30 + 1e-9 and middle <= 0.08 + 1e-9, (oid, obj.mesh.extents)


def test_complexity_rises_with_the_level():
    def mean_complexity(level: int) -> float:
        return float(np.mean([shape_complexity(build_object(ObjectSpec(
            "graded-pool", f"graded_{level}_{i:03d}", f"graded:graded_{level}_{i:03d}", units="graspable")).mesh.to_trimesh())
            for i in range(3)]))

    assert mean_complexity(0) < mean_complexity(6) - 0.1


@pytest.mark.parametrize("bad", ["graded_7_000", "graded_2_100", "graded_x_1", "cube"])
def test_an_id_outside_the_family_is_an_error_naming_it(bad):
    with pytest.raises(MeshError, match=bad):
        build_object(ObjectSpec("graded-pool", bad, f"graded:{bad}", units="graspable"))


def _rows(n: int) -> list[dict]:
    rng = np.random.default_rng(0)
    return [{"id": f"graded_{i % LEVELS}_{i // LEVELS:03d}", "complexity": float(rng.uniform(1, 2)),
             "success_share": float(rng.uniform(0, 1)), "successes": 1, "candidates": 36, "poses": 3}
            for i in range(n)]


def test_the_grid_bins_by_quantiles_with_difficulty_rising_as_the_share_falls_and_roles_are_disjoint(tmp_path):
    rows = build_grid(_rows(140), per_cell=3, seed=0)
    assert {r["complexity_bin"] for r in rows} == set(range(7)) == {r["difficulty_bin"] for r in rows}
    easiest = max(rows, key=lambda r: r["success_share"])
    hardest = min(rows, key=lambda r: r["success_share"])
    assert easiest["difficulty_bin"] == 0 and hardest["difficulty_bin"] == 6
    cells: dict = {}
    for r in rows:
        cells.setdefault((r["complexity_bin"], r["difficulty_bin"]), []).append(r["role"])
    assert all(roles.count("eval") == min(3, len(roles)) for roles in cells.values())
    assert build_grid(_rows(140), per_cell=3, seed=0) == rows, "a function of the measures and the seed"
    path = tmp_path / "m.csv"
    write_measures(rows, path)
    ev, tr = set(grid_ids("eval", path=path)), set(grid_ids("train", path=path))
    assert ev and tr and not ev & tr and len(ev | tr) == 140
    empty = next((c, d) for c in range(7) for d in range(7) if (c, d) not in cells)
    with pytest.raises(BenchError, match=f"cell {empty[0]},{empty[1]} .* is empty"):
        grid_ids("eval", empty, path=path)


def test_a_cell_is_asked_for_as_complexity_then_difficulty_and_a_bad_one_is_an_error():
    assert parse_cell("3,5") == (3, 5)
    for bad in ("3", "a,b", "7,0"):
        with pytest.raises(BenchError, match="graded cell"):
            parse_cell(bad)


def test_the_shipped_sets_come_from_the_committed_measures():
    rows = read_measures(MEASURES_FILE)
    ev = resolve_set("graded-eval")
    assert {s.id for s in ev} == {r["id"] for r in rows if r["role"] == "eval"}
    assert not {s.id for s in ev} & {s.id for s in resolve_set("graded-train")}
    first = next(r for r in rows if r["role"] == "eval")
    cell = resolve_set(f"graded-eval:{first['complexity_bin']},{first['difficulty_bin']}")
    assert first["id"] in {s.id for s in cell}
    with pytest.raises(BenchError, match="sizes"):
        resolve_set("graded-eval:0,0", units="jacquard")


def test_a_small_pool_is_measured_and_binned_from_the_command_line(tmp_path):
    """The small version of make graded-grid: bench difficulty on three pool objects, then the grid."""
    import csv
    import subprocess
    import sys

    subprocess.run([sys.executable, "-m", "bench", "difficulty", "--objects", "graded-pool", "--limit", "3",
                    "--poses", "1", "--candidates", "4", "--out", str(tmp_path / "pool")], check=True,
                   capture_output=True)
    with (tmp_path / "pool" / "difficulty.csv").open() as fh:
        measured = list(csv.DictReader(fh))
    assert [r["id"] for r in measured] == graded_ids()[:3] and all(r["candidates"] == "4" for r in measured)
    out = subprocess.run([sys.executable, "-m", "bench.objects.graded_grid", str(tmp_path / "pool" / "difficulty.csv"),
                          "--bins", "2", "--per-cell", "1", "--out", str(tmp_path / "m.csv")],
                         check=True, capture_output=True, text=True).stdout
    assert "3 objects in" in out
    rows = read_measures(tmp_path / "m.csv")
    assert {r["id"] for r in rows} == {r["id"] for r in measured}
    assert all(r["difficulty_bin"] in (0, 1) for r in rows) and any(r["role"] == "eval" for r in rows)


def test_grid_counts_keep_cells_apart_and_the_oracle_counts_scenes_with_a_held_candidate():
    from bench.results.graded_grid import cell_counts, difficulty_curve, oracle_counts, rates

    cells = {"a": (0, 0), "b": (0, 6), "c": (6, 6)}
    trials = [{"object": "a", "pose": 0, "success": True}, {"object": "a", "pose": 1, "success": True},
              {"object": "b", "pose": 0, "success": False}, {"object": "c", "pose": 0, "success": True},
              {"object": "c", "pose": 1, "skipped": "unsettled"}]
    counts = cell_counts(trials, cells)
    assert counts[0, 0].tolist() == [2, 2] and counts[0, 6].tolist() == [0, 1] and counts[6, 6].tolist() == [1, 1]
    r = rates(counts)
    assert r[0, 0] == 1.0 and r[0, 6] == 0.0 and np.isnan(r[3, 3])
    curve = difficulty_curve(counts)
    assert curve[0]["rate"] == 1.0 and curve[6]["successes"] == 1 and curve[6]["trials"] == 2 and curve[3]["rate"] is None
    labels = [{"object": "a", "pose": 0, "positives": 3}, {"object": "b", "pose": 0, "positives": 0},
              {"object": "b", "pose": 4, "positives": 2}]
    oracle = oracle_counts(labels, cells, scenes={("a", 0), ("b", 0)})
    assert oracle[0, 0].tolist() == [1, 1] and oracle[0, 6].tolist() == [0, 1], "only the runs' scenes count"


def test_a_run_on_graded_eval_is_reported_cell_by_cell(tmp_path):
    """The user's path: bench run on one cell of graded-eval, then bench report: the heatmap and the curve."""
    import subprocess
    import sys

    from bench.report import load_run, report_content, write_report

    first = next(r for r in read_measures(MEASURES_FILE) if r["role"] == "eval")
    cell = (first["complexity_bin"], first["difficulty_bin"])
    run = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "bench", "run", "--policy", "centroid", "--objects",
                    f"graded-eval:{cell[0]},{cell[1]}", "--robot", "floating", "--poses", "1", "--limit", "1",
                    "--out", str(run)], check=True, capture_output=True)
    content = report_content([load_run(run)], with_trials=False)
    grid = content["grid"]
    counts = np.array(grid["runs"][0]["cells"])
    assert counts[..., 1].sum() == 1 and counts[cell[0], cell[1], 1] == 1, "the one trial lands in its cell"
    assert {grid["heatmap"], grid["curve"]} <= set(content["images"])
    md, _ = write_report(content, tmp_path / "rep")
    assert "## Graded grid" in md.read_text() and (tmp_path / "rep" / "report_files" / grid["heatmap"]).is_file()
    from bench.measure.graded_grid import main as grid_main

    assert grid_main([str(run), str(run), "--out", str(tmp_path / "grid")]) == 0
    text = (tmp_path / "grid" / "grid.md").read_text()
    assert "| centroid | 1/1 = 100.0%" in text or "| centroid | 0/1 = 0.0%" in text
    assert "| centroid | centroid | 1 | 0 | 0 |" in text, "the paired test of the two runs"
    assert (tmp_path / "grid" / "heatmap.png").stat().st_size > 0


def test_a_generator_piece_that_is_not_a_solid_is_an_error_naming_the_object(monkeypatch):
    import trimesh

    import bench.objects.asset as asset

    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]])
    monkeypatch.setattr(asset, "graded_pieces", lambda oid: graded_pieces(oid) + [flat])
    with pytest.raises(MeshError, match=r"graded_0_004.*piece 1 non-watertight or flat"):
        build_object(ObjectSpec("graded-pool", "graded_0_004", "graded:graded_0_004", units="graspable"))


def test_a_graded_run_reads_back_cell_by_cell_from_python():
    from bench import open_run

    from pathlib import Path

    baselines = Path(__file__).resolve().parents[1] / "results" / "baselines"
    res = open_run(baselines / "graded-grid" / "centroid_graded-eval_ur5")
    rows = res.per_cell()
    assert sum(r["trials"] for r in rows) == res.trials and sum(r["successes"] for r in rows) == res.successes
    assert len(rows) == 44 and all(0 <= r["rate"] <= 1 for r in rows)
    with pytest.raises(BenchError, match="not a run on graded objects"):
        open_run(baselines / "centroid_ycb_ur5").per_cell()
