"""`bench dataset --rerender`: a labelled set seen through another camera and appearance keeps its
scenes, split and labels, and the carried labels replay in the new set's own scenes."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from bench.cli import main
from bench.data.jacquard import read_grasps_txt
from bench.measure.replay import replay


@pytest.fixture(scope="module")
def source(shapes_dataset):
    return shapes_dataset  # conftest.py: read only here (--rerender writes elsewhere)


@pytest.fixture(scope="module")
def carried(source, tmp_path_factory):
    out = tmp_path_factory.mktemp("jq") / "set"
    assert main(["dataset", "--rerender", str(source), "--camera", "jacquard", "--appearance", "random",
                 "--out", str(out), "--workers", "1"]) == 0
    return out


def _records(folder: Path) -> list[dict]:
    return [json.loads(x) for x in (folder / "scenes.jsonl").read_text().splitlines()]


def test_the_same_scenes_and_split_in_the_new_camera(source, carried):
    src, dst = _records(source), _records(carried)
    assert [(r["object"], r["pose"], r["scene_seed"], r["object_pose"]) for r in src] == \
           [(r["object"], r["pose"], r["scene_seed"], r["object_pose"]) for r in dst]
    assert (carried / "splits.json").read_bytes() == (source / "splits.json").read_bytes()
    meta = json.loads((carried / "dataset.json").read_text())
    assert meta["config"]["scene"]["camera"]["width"] == 1024 and meta["config"]["scene"]["appearance"] == "random"
    assert meta["config"]["scene"]["physics"] == json.loads((source / "dataset.json").read_text())["config"]["scene"]["physics"]
    for r in dst:
        depth = cv2.imread(str(carried / r["folder"] / f"{r['image']}_perfect_depth.tiff"), cv2.IMREAD_UNCHANGED)
        assert depth.shape == (1024, 1024) and abs(float(np.median(depth)) - 1.5) < 0.01  # the table at 1.5 m
        assert np.allclose(r["K"][0][0], 1902, atol=2)


def test_labels_land_on_the_same_part_of_the_object(source, carried):
    """Every line is carried or dropped (and counted); a carried centre is on the object in the
    new mask exactly when the source centre was on it in the old one, and its opening is
    scaled by the ratio of the cameras' pixels per metre at the object."""
    for s, d in zip(_records(source), _records(carried)):
        a = read_grasps_txt(source / s["folder"] / f"{s['image']}_grasps.txt")
        b = read_grasps_txt(carried / d["folder"] / f"{d['image']}_grasps.txt")
        assert len(b) + d["labels_dropped"] >= len(a) and len(b) >= 0.9 * len(a)
        if not a:
            continue
        ma = cv2.imread(str(source / s["folder"] / f"{s['image']}_mask.png"), 0) > 0
        mb = cv2.imread(str(carried / d["folder"] / f"{d['image']}_mask.png"), 0) > 0
        ratio = np.median([g.opening for g in b]) / np.median([g.opening for g in a])
        scale = (1902 / 1.5) / (386.27 / 0.7)  # px per metre at the table, jacquard / graspbench
        assert 0.9 * scale < ratio < 1.25 * scale
        on_a = np.mean([ma[int(round(g.y)), int(round(g.x))] for g in a])
        on_b = np.mean([mb[int(round(g.y)), int(round(g.x))] for g in b])
        assert abs(on_a - on_b) < 0.1


def test_carried_labels_replay_in_the_new_sets_own_scenes(carried):
    """replay() rebuilds each scene with the set's recorded camera and executes the line from
    the new image's depth: the carried positives still hold."""
    report = replay(carried, samples=8, seed=2)
    assert report["replayed"] == 8 and report["rate"] >= 0.85, report


def test_a_second_run_resumes_and_bad_sources_are_refused(source, carried, tmp_path, capsys):
    assert main(["dataset", "--rerender", str(source), "--camera", "jacquard", "--appearance", "random",
                 "--out", str(carried), "--workers", "1"]) == 0
    assert '"images": 0' in capsys.readouterr().out  # nothing redone
    assert main(["dataset", "--rerender", str(tmp_path), "--camera", "jacquard", "--out", str(tmp_path / "o")]) == 2
    assert f"{tmp_path}: no scenes.jsonl" in capsys.readouterr().err
    assert main(["dataset", "--rerender", str(source), "--physics", "jacquard-sgt", "--out", str(tmp_path / "o")]) == 2
    assert "--rerender keeps the physics" in capsys.readouterr().err
    assert main(["dataset", "--rerender", str(source), "--limit", "1", "--candidates", "5",
                 "--out", str(tmp_path / "o")]) == 2
    assert "drop --limit, --candidates" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
