"""Dex-Net-like policy: the antipodal sampler, aligned crops, the cross-entropy method, scorers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bench.camera import CameraConfig
from policies.dexnet.cem import CEMConfig, cross_entropy_search
from policies.dexnet.crops import aligned_crops
from policies.dexnet.sampler import sample_antipodal

K = CameraConfig().K


def _box_scene(angle_deg: float, size=(30, 80), shape=(320, 320)):
    depth = np.full(shape, 0.70, np.float32)
    box = np.round(cv2.boxPoints(((160, 160), size, angle_deg))).astype(np.int32)
    cv2.fillPoly(depth, [box], 0.65)
    mask = depth < 0.69
    return depth, mask


def test_sampler_finds_the_two_antipodal_faces_of_a_box() -> None:
    depth, mask = _box_scene(0.0, size=(30, 80))  # 30 px wide in x, 80 px tall in y
    c = sample_antipodal(depth, mask, K, np.random.default_rng(0))
    assert len(c) > 50
    # Contacts lie on the box's two long faces (x = 145 and x = 175, give or take the edge
    # band), and every pair spans it: the 80 px side does not fit the 10 cm gripper (59 px).
    xs = np.concatenate([c.p1[:, 0], c.p2[:, 0]])
    assert np.all(np.minimum(np.abs(xs - 145), np.abs(xs - 175)) <= 4)
    assert np.all(np.sign(c.p1[:, 0] - 160) != np.sign(c.p2[:, 0] - 160))
    # The depth is sampled 0.5-4 cm below the box top.
    assert np.all((c.depth >= 0.65 + 0.005 - 1e-4) & (c.depth <= 0.65 + 0.04 + 1e-4))


def test_sampler_finds_nothing_on_a_flat_plane() -> None:
    depth = np.full((320, 320), 0.7, np.float32)
    assert len(sample_antipodal(depth, None, K, np.random.default_rng(0))) == 0


def test_a_rotated_box_gives_the_same_crop() -> None:
    straight, _ = _box_scene(0.0)
    turned, _ = _box_scene(35.0)
    centre = np.array([[160.0, 160.0]])
    # graspbench's theta turns clockwise on screen; cv2.boxPoints' angle does too.
    a = aligned_crops(straight, centre, np.array([0.0]), np.array([0.68]))
    b = aligned_crops(turned, centre, np.array([35.0]), np.array([0.68]))
    assert np.mean(np.abs(a - b) > 0.01) < 0.08  # only the rasterised outline differs
    assert a[0, 16, 16] == pytest.approx(0.65 - 0.68, abs=1e-4) and a[0, 16, 0] == pytest.approx(0.02, abs=1e-4)


def test_cem_concentrates_on_the_best_mode_of_a_known_score() -> None:
    rng = np.random.default_rng(0)
    X0 = rng.uniform(0, 100, size=(250, 2))
    best, other = np.array([70.0, 30.0]), np.array([20.0, 80.0])

    def score(X: np.ndarray) -> np.ndarray:  # two modes, the first higher
        return (np.exp(-np.sum((X - best) ** 2, 1) / 50) + 0.6 * np.exp(-np.sum((X - other) ** 2, 1) / 50))

    X, S = cross_entropy_search(X0, score, lambda X: np.ones(len(X), bool), rng, CEMConfig())
    assert np.linalg.norm(X[0] - best) < 3
    assert np.linalg.norm(X[0] - best) < np.linalg.norm(X0[np.argmax(score(X0))] - best) + 1e-9


def test_shipped_scorer_ranks_held_out_positives_above_negatives(shapes_dataset) -> None:
    """On objects it never saw (the `shapes` set; it was trained on `random`), the shipped
    scorer's ROC AUC is above chance. (On the test split of its data set it is reported in
    the README: `python -m policies.dexnet.train policies/dexnet/weights data/random400`.)"""
    import torch

    from bench.data.jacquard import iter_jacquard
    from policies.dexnet.model import GQCNN, GQConfig
    from policies.dexnet.policy import DexNet
    from policies.dexnet.train import DexNetTask
    from policies.training.data import TrainingImage, read_candidates
    from policies.training.weights import load_state, read_config

    images = [TrainingImage("", s.object_id, s.rgb, s.depth, np.zeros((0, 2, 2)), np.zeros(0), [],
                            read_candidates(shapes_dataset / s.object_id / f"{s.image_id}_candidates.jsonl"))
              for s in iter_jacquard(shapes_dataset)]
    labels = [ok for im in images for _, ok in im.candidates]
    assert 0 < sum(labels) < len(labels)
    model = GQCNN(GQConfig(**read_config(DexNet.shipped)["model"]))
    load_state(DexNet.shipped, model)
    model.eval()
    with torch.no_grad():
        auc = DexNetTask().validate(model, images, torch.device("cpu"))["val_auc"]
    assert auc > 0.6, auc
