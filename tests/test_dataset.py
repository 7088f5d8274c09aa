"""Jacquard-style generation: layout, honest labels, splits, resume after a kill, eval-rect."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bench.engine.rect_eval import RectEvalConfig, eval_rect
from bench.engine.given_grasp import run_given_grasp
from bench.data.jacquard import iter_jacquard, read_grasps_txt
from bench.data.splits import make_splits
from bench.labelling.generate import DatasetConfig, generate
from bench.measure.replay import replay

# two jaw sizes (the default width and one other): every retest path, at two fifths of the five sizes' cost
SMALL = DatasetConfig(objects="shapes", scenes_per_object=2, limit=3,
                      sampler=replace(DatasetConfig().sampler, candidates=8), jaw_sizes=(0.02, 0.06))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    generate(SMALL, out, show_progress=False)
    return out


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "scenes.jsonl").read_text().splitlines()]


def test_layout_follows_jacquard(dataset):
    recs = _records(dataset)
    assert len(recs) == 6 and recs == sorted(recs, key=lambda r: (r["object"], r["pose"]))
    for r in recs:
        prefix = dataset / r["folder"] / r["image"]
        for kind in ("RGB.png", "perfect_depth.tiff", "mask.png", "grasps.txt", "candidates.jsonl"):
            assert Path(f"{prefix}_{kind}").is_file(), kind
        cands = [json.loads(line) for line in Path(f"{prefix}_candidates.jsonl").read_text().splitlines()]
        assert len(cands) == r["candidates"] == SMALL.sampler.candidates
        assert all(c["success"] or c["reason"] for c in cands)  # every negative has its reason
        lines = read_grasps_txt(f"{prefix}_grasps.txt")
        assert len(lines) == sum(len(c["working_jaws_m"]) for c in cands) == r["grasp_lines"]
        assert {j for c in cands for j in c["working_jaws_m"]} <= set(SMALL.jaw_sizes)
    meta = json.loads((dataset / "dataset.json").read_text())
    assert meta["seed"] == 0 and meta["config"]["objects"] == "shapes"
    assert meta["positives"] > 0 and meta["candidates"] - meta["positives"] > 0  # both kinds kept


def test_generated_data_reads_back_as_jacquard(dataset):
    samples = list(iter_jacquard(dataset))
    assert len(samples) == 6
    s = samples[0]
    assert s.depth.dtype.name == "float32" and s.mask.dtype == bool and s.rgb.shape[2] == 3
    rec = next(r for r in _records(dataset) if r["image"] == s.image_id or s.image_id in r["image"])
    written = read_grasps_txt(dataset / rec["folder"] / f"{rec['image']}_grasps.txt")
    assert [g.line() for g in s.grasps] == [g.line() for g in written]


def test_a_replayed_positive_succeeds_and_a_replayed_negative_fails(dataset):
    report = replay(dataset, samples=12, seed=1)
    assert report["replayed"] == 12 and report["rate"] >= 0.95, report
    for r in _records(dataset):
        cands = [json.loads(x) for x in (dataset / r["folder"] / f"{r['image']}_candidates.jsonl").read_text().splitlines()]
        empty = [c for c in cands if c["reason"] == "empty"]
        if empty:
            out = run_given_grasp("shapes", r["object"], r["scene_seed"], empty[0]["grasp"], robot="floating", jaw_m=0.02)
            assert not out["success"] and out["reason"] == "empty"
            return
    pytest.fail("no negative with reason 'empty' in the small dataset")


def test_framing_counts_objects_cut_by_the_border_or_out_of_view(dataset):
    from bench.data.framing import framing_warning, mask_framing

    mask = np.zeros((8, 8), np.uint8)
    assert mask_framing(mask) == "out_of_view"
    mask[3:5, 3:5] = 255
    assert mask_framing(mask) == "whole"
    mask[3:5, 0] = 255
    assert mask_framing(mask) == "cut"
    framing = json.loads((dataset / "dataset.json").read_text())["framing"]
    assert framing["all"] == {"whole": 6, "cut": 0, "out_of_view": 0}  # the shapes fit the view
    assert framing_warning(dataset, framing["all"]) is None
    assert "2 of 6 images" in framing_warning(dataset, {"whole": 4, "cut": 1, "out_of_view": 1})


def test_an_object_set_is_checked_for_framing_before_labelling(capsys):
    from bench.measure.framing import main

    assert main(["--objects", "shapes", "--limit", "2", "--scenes", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["all"] == {"whole": 2, "cut": 0, "out_of_view": 0} and doc["left_out"] == {}


@pytest.mark.parametrize("sizes", ["0.02,x", "0.02,0.02", "0,0.06"])
def test_bad_jaw_sizes_are_one_error_line(sizes, tmp_path, capsys):
    from bench.cli import main

    assert main(["dataset", "--objects", "shapes", "--jaw-sizes", sizes, "--out", str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err
    assert f"--jaw-sizes {sizes}" in err and "Traceback" not in err and not (tmp_path / "ds").exists()


def test_object_wise_split_never_leaks():
    images = [(f"obj{i % 7}", f"obj{i % 7}/{i}_x") for i in range(40)]
    s = make_splits(images, seed=3)
    objs = s["object_wise"]["objects"]
    assert not set(objs["train"]) & set(objs["test"]) and not set(objs["val"]) & set(objs["test"])
    side = {i: name for name, ims in s["object_wise"]["images"].items() for i in ims}
    for o, i in images:
        assert side[i] in ("train", "val", "test")
        assert all(side[j] == side[i] for p, j in images if p == o)  # all of an object's images together
    assert make_splits(images, seed=3) == s and make_splits(images, seed=4) != s
    iw = s["image_wise"]["images"]
    assert sorted(iw["train"] + iw["val"] + iw["test"]) == sorted(i for _, i in images)
    assert len(iw["test"]) == 8  # 4:1


def test_an_extended_data_set_keeps_its_split():
    """More objects and more scenes per object: the earlier objects and images keep their
    sides (a network trained on the small set never meets its training objects in the large
    set's test split); the new objects are split 4:1 among themselves."""
    small = [(f"obj{o:02d}", f"obj{o:02d}/{k}_x") for o in range(20) for k in range(2)]
    large = [(f"obj{o:02d}", f"obj{o:02d}/{k}_x") for o in range(60) for k in range(4)]
    before = make_splits(small, seed=0)
    after = make_splits(large, seed=0, earlier=before)
    for name in ("train", "val", "test"):
        assert set(before["object_wise"]["objects"][name]) <= set(after["object_wise"]["objects"][name])
        assert set(before["object_wise"]["images"][name]) <= set(after["object_wise"]["images"][name])
        assert set(before["image_wise"]["images"][name]) <= set(after["image_wise"]["images"][name])
    side = {o: n for n, objs in after["object_wise"]["objects"].items() for o in objs}
    assert all(i in after["object_wise"]["images"][side[o]] for o, i in large)  # new scenes join their object
    new_test = set(after["object_wise"]["objects"]["test"]) - set(before["object_wise"]["objects"]["test"])
    assert len(new_test) == 8  # 20% of the 40 new objects
    assert make_splits(large, seed=0) != after  # split afresh, the earlier objects would move
    assert make_splits(small, seed=0, earlier=before) == before


def test_generate_keeps_the_split_a_folder_already_has(dataset, tmp_path):
    """`bench dataset` writing a folder's splits.json again (resumed or extended) keeps the
    sides the folder had: here an object moved by hand to test stays there."""
    import shutil

    folder = tmp_path / "again"
    shutil.copytree(dataset, folder)
    splits = json.loads((folder / "splits.json").read_text())
    ow = splits["object_wise"]
    moved = ow["objects"]["train"][0]
    ow["objects"]["train"].remove(moved)
    ow["objects"]["test"].append(moved)
    images = [i for i in ow["images"]["train"] if i.startswith(f"{moved}/")]
    ow["images"]["train"] = [i for i in ow["images"]["train"] if i not in images]
    ow["images"]["test"] += images
    (folder / "splits.json").write_text(json.dumps(splits))
    generate(SMALL, folder, show_progress=False)  # every image is there: only the files at the end are written
    kept = json.loads((folder / "splits.json").read_text())["object_wise"]
    assert moved in kept["objects"]["test"] and set(images) <= set(kept["images"]["test"])


def _tree(root: Path) -> dict[str, bytes]:
    skip = {"generation_stats.json", "dataset.json", "timings.jsonl", "starts.jsonl"}  # timings, starts, the commit
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file() and p.name not in skip}


def test_resume_after_a_kill_gives_the_same_files(dataset, tmp_path):
    cmd = [sys.executable, "-m", "bench", "dataset", "--objects", "shapes", "--scenes-per-object", "2", "--limit", "3",
           "--candidates", "8", "--jaw-sizes", "0.02,0.06", "--workers", "2", "--out", str(tmp_path / "killed")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scenes = tmp_path / "killed" / "scenes.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and (not scenes.is_file() or len(scenes.read_text().splitlines()) < 2):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(scenes.read_text().splitlines()) < 6  # it really was interrupted
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert _tree(tmp_path / "killed") == _tree(dataset)


def test_eval_rect_reports_accuracy_and_agreement(dataset, tmp_path):
    summary = eval_rect(RectEvalConfig(policy="centroid", split="all"), dataset, tmp_path / "er", show_progress=False)
    from bench.results.summary import check_summary

    check_summary(summary, "eval-rect")  # the same summary schema as bench run's
    assert summary["metric_name"] == "Rectangle metric" and summary["trials"] + summary["skipped_without_ground_truth"] == 6
    assert 0 <= summary["ci95"][0] <= summary["success_rate"] <= summary["ci95"][1] <= 1
    agree = summary["agreement_with_simulation"]
    assert agree["simulated"] == summary["trials"]
    assert agree["rect_correct_sim_success"] + agree["rect_correct_sim_fail"] == summary["successes"]
    for name in ("summary.json", "trials.jsonl", "per_object.md", "per_object.csv"):
        assert (tmp_path / "er" / name).is_file()
    test_only = eval_rect(RectEvalConfig(policy="random", split="test", simulate=False), dataset, tmp_path / "t",
                          show_progress=False)
    assert test_only["trials"] + test_only["skipped_without_ground_truth"] < 6

    # A committed eval-rect folder has no config.json: its recheck re-makes it from the summary's config, on the
    # first object's images only, and every re-made image matches.
    from bench.measure.recheck_baselines import remake
    from bench.results.recheck import recheck

    remake("er", tmp_path / "fresh", tmp_path, limit=1)
    fresh = [json.loads(line) for line in (tmp_path / "fresh" / "er" / "trials.jsonl").read_text().splitlines()]
    assert fresh and len({r["object"] for r in fresh}) == 1 and len(fresh) < summary["trials"]
    assert recheck(tmp_path / "fresh" / "er", tmp_path / "er") == (len(fresh), len(fresh), len(fresh))
