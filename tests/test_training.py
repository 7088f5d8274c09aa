"""The training loop's schedule and record, and choosing weights by simulated success
(`bench train --snapshot-every`, `bench select`), on a tiny data set and a tiny model."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from bench.errors import BenchError
from policies.training.loop import TrainConfig, learning_rate


def test_the_learning_rate_warms_up_decays_and_then_holds():
    cfg = TrainConfig(lr=1e-3, warmup_epochs=2, decay="cosine", decay_epochs=10, min_lr_fraction=0.01)
    assert learning_rate(cfg, 0.0) == pytest.approx(1e-5)
    assert learning_rate(cfg, 1.0) < learning_rate(cfg, 2.0) == pytest.approx(1e-3)
    rates = [learning_rate(cfg, e / 4) for e in range(8, 41)]
    assert all(a >= b for a, b in zip(rates, rates[1:]))  # never rises after the warm-up
    assert learning_rate(cfg, 6.0) == pytest.approx(1e-5 + (1e-3 - 1e-5) / 2)  # half way down
    assert learning_rate(cfg, 10.0) == learning_rate(cfg, 30.0) == pytest.approx(1e-5)  # extended runs hold
    step = replace(cfg, decay="step", warmup_epochs=0)
    assert [learning_rate(step, e) for e in (0, 4.9, 5, 9.9, 10)] == pytest.approx([1e-3, 1e-3, 1e-4, 1e-4, 1e-5])
    assert learning_rate(TrainConfig(), 123.4) == TrainConfig().lr  # the paper's constant rate by default
    with pytest.raises(BenchError, match="decay_epochs"):
        TrainConfig(decay="cosine", decay_epochs=0)


@pytest.fixture(scope="module")
def shapes_data(shapes_dataset) -> Path:
    return shapes_dataset  # conftest.py: read only here


def test_snapshots_resumes_and_selection_by_simulated_success(shapes_data, tmp_path, capsys):
    from bench.cli import main

    run = tmp_path / "run"
    train = ["train", "ddnet", "--data", str(shapes_data), "--out", str(run), "--batch-size", "2", "--threads", "1",
             "--model-opt", "input_size=64", "--model-opt", "channels=16", "--model-opt", "depth=2",
             "--snapshot-every", "1", "--warmup-epochs", "0.5", "--decay", "cosine", "--decay-epochs", "3"]
    assert main(train + ["--epochs", "1"]) == 0
    # Resumed with the data's path written another way: the same data, so the same run.
    other_spelling = ["--data", f"{shapes_data}/../{shapes_data.name}"]
    assert main(train[:2] + other_spelling + train[4:] + ["--epochs", "2", "--resume"]) == 0
    record = json.loads((run / "weights" / "training.json").read_text())
    assert [r["at_epoch"] for r in record["resumes"]] == [1]  # every resume is in the record
    assert record["train"]["decay"] == "cosine" and record["train"]["warmup_epochs"] == 0.5
    assert sorted(p.name for p in (run / "snapshots").iterdir()) == ["epoch_001", "epoch_002"]
    # A finished run whose checkpoint was dropped is not trained again from epoch 1 over its weights.
    weights_before = (run / "weights" / "model.safetensors").read_bytes()
    parked = tmp_path / "parked.pt"
    (run / "checkpoint.pt").rename(parked)
    assert main(train + ["--epochs", "3", "--resume"]) == 2
    assert "finished run without its checkpoint" in capsys.readouterr().err
    assert (run / "weights" / "model.safetensors").read_bytes() == weights_before
    parked.rename(run / "checkpoint.pt")

    assert main(["select", "ddnet", str(run), "--data", str(shapes_data), "--min-scenes", "2", "--workers", "0"]) == 0
    doc = json.loads((run / "selection.json").read_text())
    # The final export is the last epoch's snapshot byte for byte: it runs once, under the snapshot's label.
    assert set(doc["candidates"]) == {"epoch_001", "epoch_002"} and doc["final_is"] == "epoch_002"
    assert (run / "weights" / "model.safetensors").read_bytes() == \
        (run / "snapshots" / "epoch_002" / "model.safetensors").read_bytes()
    assert ("chosen_vs_final" in doc) == (doc["chosen"] != "epoch_002")
    trials = {r["trials"] + r["unsettled"] for r in doc["candidates"].values()}
    scenes = doc["validation"][0]["validation_objects"] * doc["validation"][0]["poses"]
    assert trials == {scenes} and scenes >= 2
    best = max(r["successes"] for r in doc["candidates"].values())
    assert doc["candidates"][doc["chosen"]]["successes"] == best
    chosen = Path(doc["candidates"][doc["chosen"]]["weights"])
    assert (run / "selected" / "model.safetensors").read_bytes() == (chosen / "model.safetensors").read_bytes()
    selected = json.loads((run / "selected" / "training.json").read_text())
    assert selected["selection"]["chosen"] == doc["chosen"] and selected["exported_epoch"] == doc["chosen_epoch"]
    # Every candidate ran on the same scenes.
    seeds = [sorted((json.loads(line)["object"], json.loads(line)["scene_seed"])
                    for line in (Path(r["runs"][0]) / "trials.jsonl").read_text().splitlines())
             for r in doc["candidates"].values()]
    assert all(s == seeds[0] for s in seeds)

    # --depth both: every candidate also on the same scenes with stereo depth (the camera profile's head: this
    # data set has no stereo depth of its own), its successes summed over the two; the perfect runs are reused.
    assert main(["select", "ddnet", str(run), "--data", str(shapes_data), "--min-scenes", "2", "--workers", "0",
                 "--depth", "both"]) == 0
    both = json.loads((run / "selection.json").read_text())
    assert both["depth"] == "both" and [v.get("depth", "perfect") for v in both["validation"]] == ["perfect", "stereo"]
    for label, r in both["candidates"].items():
        assert r["trials"] + r["unsettled"] == 2 * scenes
        perfect, stereo = (Path(x) for x in r["runs"])
        assert perfect == run / "selection" / label and stereo == run / "selection-stereo" / label
        assert "stereo" in json.loads((stereo / "config.json").read_text())
        assert "stereo" not in json.loads((perfect / "config.json").read_text())
        assert r["successes"] >= doc["candidates"][label]["successes"]  # the perfect runs' successes and more
        assert r["by_depth"]["perfect"]["successes"] == doc["candidates"][label]["successes"]
        assert sum(d["successes"] for d in r["by_depth"].values()) == r["successes"]
    assert "depth" not in doc  # a perfect-depth selection's record is as it was

    # --install: the shipped weights run on the same scenes; two scenes a depth cannot make a significant win,
    # so nothing is installed, and the record holds the paired comparison at each depth.
    from bench.policy import import_factory, resolve_policy

    shipped = Path(import_factory("ddnet", resolve_policy("ddnet")[0]).shipped) / "model.safetensors"
    before = shipped.read_bytes()
    kept = tmp_path / "kept"
    assert main(["select", "ddnet", str(run), "--data", str(shapes_data), "--min-scenes", "2", "--workers", "0",
                 "--depth", "both", "--install", "--keep-runs", str(kept)]) == 2
    assert "do not beat the shipped ones" in capsys.readouterr().err and shipped.read_bytes() == before
    vs = json.loads((run / "selection.json").read_text())
    assert vs["shipped"]["runs"] == [str(run / "selection" / "shipped"), str(run / "selection-stereo" / "shipped")]
    assert set(vs["candidates"]) == set(both["candidates"])  # the shipped weights are never a candidate
    assert vs["chosen_vs_shipped"]["beats"] is False and set(vs["chosen_vs_shipped"]["by_depth"]) == {"perfect", "stereo"}
    assert sum(d["chosen_only"] for d in vs["chosen_vs_shipped"]["by_depth"].values()) == \
        vs["chosen_vs_shipped"]["chosen_only"] <= 2 * scenes
    # --keep-runs: the chosen and shipped weights' runs, named relative to the copy, compare as the originals do.
    copy = json.loads((kept / "selection.json").read_text())
    from bench.results.compare import compare_runs

    for a, b, c, d in zip(copy["candidates"][copy["chosen"]]["runs"], copy["shipped"]["runs"],
                          vs["candidates"][vs["chosen"]]["runs"], vs["shipped"]["runs"]):
        assert compare_runs(kept / a, kept / b)["table"] == compare_runs(Path(c), Path(d))["table"]


def test_selection_needs_snapshots(tmp_path, shapes_data):
    from bench.engine import selection
    from bench.engine.selection import SelectConfig, select
    from policies.training import loop, weights

    # The selection names the training's files without importing torch: the same names.
    assert (selection.SNAPSHOTS, selection.WEIGHTS_FILE, selection.CONFIG_FILE, selection.RECORD_FILE) == \
        (loop.SNAPSHOTS, weights.WEIGHTS_FILE, weights.CONFIG_FILE, weights.RECORD_FILE)

    with pytest.raises(BenchError, match="snapshot-every"):
        select("ddnet", tmp_path, shapes_data, SelectConfig())


def _fake_weights(folder: Path, content: bytes) -> Path:
    folder.mkdir(parents=True)
    (folder / "model.safetensors").write_bytes(content)
    (folder / "config.json").write_text("{}")
    return folder


def test_candidates_from_an_epoch_on(tmp_path, capsys):
    from bench.cli import main
    from bench.engine.selection import candidates

    run = tmp_path / "run"
    for epoch in (10, 20, 30):
        _fake_weights(run / "snapshots" / f"epoch_{epoch:03d}", f"epoch {epoch}".encode())
    assert list(candidates(run)) == ["epoch_010", "epoch_020", "epoch_030"]
    assert list(candidates(run, from_epoch=20)) == ["epoch_020", "epoch_030"]
    assert list(candidates(run, from_epoch=30)) == ["epoch_030"]
    with pytest.raises(BenchError, match="no snapshot of epoch 31 or later .the last is epoch_030"):
        candidates(run, from_epoch=31)
    # The final export, when it is no snapshot's copy, stays a candidate whatever the epoch; when it is the
    # copy of a snapshot left out, it is a candidate of its own.
    final = _fake_weights(run / "weights", b"epoch 35")
    assert list(candidates(run, from_epoch=40)) == ["final"]
    final.joinpath("model.safetensors").write_bytes(b"epoch 30")
    assert list(candidates(run, from_epoch=20)) == ["epoch_020", "epoch_030"]
    assert list(candidates(run, from_epoch=40)) == ["final"]
    # From the command line: the error names the run and its last snapshot.
    (run / "weights" / "model.safetensors").unlink()
    assert main(["select", "ddnet", str(run), "--data", str(tmp_path), "--from-epoch", "50"]) == 2
    assert "no snapshot of epoch 50 or later" in capsys.readouterr().err


def _images(objects: dict[str, int]):
    import numpy as np

    from policies.training.data import TrainingImage

    z = np.zeros((2, 2))
    return [TrainingImage(f"{o}/{i}", o, z, z, z, z, []) for o, n in objects.items() for i in range(n)]


def test_training_subsets_are_whole_objects_and_nested():
    from policies.training.loop import subset_by_object

    images = _images({f"o{k}": 1 + k % 3 for k in range(30)})
    small, large = subset_by_object(images, 10, seed=0), subset_by_object(images, 30, seed=0)
    assert 10 <= len(small) <= 12 and 30 <= len(large) <= 32
    for part in (small, large):  # every chosen object with all of its images
        for oid in {im.object_id for im in part}:
            assert sum(im.object_id == oid for im in part) == sum(im.object_id == oid for im in images)
    assert {im.key for im in small} <= {im.key for im in large}
    assert {im.key for im in subset_by_object(images, 10, seed=1)} != {im.key for im in small}


def test_training_on_two_data_sets_uses_both(shapes_data, tmp_path):
    import shutil

    from bench.cli import main

    other = tmp_path / "copy_of_shapes"
    shutil.copytree(shapes_data, other)
    base = ["train", "ddnet", "--batch-size", "2", "--threads", "1", "--epochs", "1", "--model-opt", "input_size=64",
            "--model-opt", "channels=16", "--model-opt", "depth=2"]
    assert main(base + ["--data", str(shapes_data), "--out", str(tmp_path / "one")]) == 0
    assert main(base + ["--data", str(shapes_data), "--data", str(other), "--out", str(tmp_path / "two")]) == 0
    one = json.loads((tmp_path / "one" / "weights" / "training.json").read_text())
    two = json.loads((tmp_path / "two" / "weights" / "training.json").read_text())
    assert two["split"]["train_images"] == 2 * one["split"]["train_images"]
    assert two["split"]["train_objects"] == 2 * one["split"]["train_objects"]
    assert len(two["dataset"]["parts"]) == 2
    # Selection on both sets' validation objects: a candidate's count is the sum over the sets.
    run = tmp_path / "two"
    assert main(["select", "ddnet", str(run), "--data", str(shapes_data), "--data", str(other), "--min-scenes", "2",
                 "--workers", "0"]) == 0
    doc = json.loads((run / "selection.json").read_text())
    final = doc["candidates"]["final"]
    assert len(doc["validation"]) == 2 and len(final["runs"]) == 2
    per_set = [json.loads((Path(r) / "summary.json").read_text()) for r in final["runs"]]
    assert final["successes"] == sum(s["successes"] for s in per_set)
    assert final["trials"] == sum(s["trials"] for s in per_set)


def test_the_learning_curve_study_trains_each_point_and_resumes(shapes_data, tmp_path):
    from bench.measure.learning_curve import main

    args = ["ddnet", "--data", str(shapes_data), "--out", str(tmp_path / "curve"), "--sizes", "4,2",
            "--iterations", "2", "--iteration-points", "2,4", "--batch-size", "2", "--min-scenes", "2",
            "--threads", "1", "--model-opt", "input_size=64", "--model-opt", "channels=16", "--model-opt", "depth=2"]
    assert main(args) == 0
    doc = json.loads((tmp_path / "curve" / "curve.json").read_text())
    # Sizes asked for largest first (as make curve-ddnet-large does) come out in ascending order.
    sizes = [p["train_images"] for p in doc["by_size"]]
    assert len(sizes) == 2 and sizes[0] < sizes[1]
    assert [p["iterations"] for p in doc["by_iterations"]] == sorted(p["iterations"] for p in doc["by_iterations"])
    assert len({p["trials"] for p in doc["by_size"] + doc["by_iterations"]}) == 1  # the same validation scenes
    # The points are scored in simulation: the rectangle metric runs only after the last epoch.
    history = json.loads((tmp_path / "curve" / "size_2" / "weights" / "training.json").read_text())["history"]
    assert len(history) >= 2 and all("val_loss" not in h for h in history[:-1]) and "val_loss" in history[-1]
    assert all("train_loss" in p for p in doc["by_size"] + doc["by_iterations"])
    assert "val_loss" in doc["by_iterations"][-1] and all("val_loss" in p for p in doc["by_size"])
    assert main(args) == 0  # again: everything resumes, the same curve
    assert json.loads((tmp_path / "curve" / "curve.json").read_text()) == doc
    # On another machine with only the committed curve.json: no point is trained or run again.
    for folder in ("size_2", "size_4", "iterations"):
        shutil.rmtree(tmp_path / "curve" / folder)
    assert main(args) == 0
    assert json.loads((tmp_path / "curve" / "curve.json").read_text()) == doc
    assert not (tmp_path / "curve" / "size_2").exists() and not (tmp_path / "curve" / "iterations").exists()
    assert "validation success" in (tmp_path / "curve" / "curve.md").read_text()


def test_a_win_summed_over_two_depths_does_not_hide_a_loss_at_one(tmp_path):
    """--install's rule: weights far better with stereo depth but significantly worse with perfect depth do not beat."""
    from bench.engine.selection import paired_against

    def run(name: str, outcomes: list[bool]) -> str:
        folder = tmp_path / name
        folder.mkdir()
        (folder / "trials.jsonl").write_text("".join(
            json.dumps({"object": f"o{k}", "pose": 0, "scene_seed": k, "success": ok, "reason": None if ok else "slipped"})
            + "\n" for k, ok in enumerate(outcomes)))
        (folder / "summary.json").write_text(json.dumps({"successes": sum(outcomes), "trials": len(outcomes)}))
        return str(folder)

    bases = [(None, "perfect", None, 10), (None, "stereo", None, 30)]
    chosen = {"runs": [run("cp", [False] * 10), run("cs", [True] * 30)]}
    shipped = {"runs": [run("sp", [True] * 8 + [False] * 2), run("ss", [False] * 30)]}
    vs = paired_against(chosen, shipped, bases)
    assert (vs["chosen_only"], vs["shipped_only"]) == (30, 8) and vs["p_value"] < 0.001
    assert vs["loses_at"] == ["perfect"] and vs["beats"] is False
    assert paired_against(chosen | {"runs": [chosen["runs"][1]]}, shipped | {"runs": [shipped["runs"][1]]},
                          bases[1:])["beats"] is True
