"""Camera profiles (--camera): each renders what its intrinsics say, and in each the
observation is the robot-free scene's (the parked robot is never drawn; a wide camera would
otherwise catch the UR5's base at its edge)."""

import numpy as np
import pytest

from bench.camera import CAMERAS, metres_to_px
from bench.objects.sets import find_object, resolve_set
from bench.sim.object_sim import ObjectSim
from bench.sim.robot import ROBOTS
from bench.sim.scene import SceneConfig
from bench.sim.trial import TrialConfig


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("camera", sorted(CAMERAS))
def test_every_camera_sees_the_scene_without_the_parked_robot(camera, robot):
    sim = ObjectSim.open(find_object(resolve_set("shapes"), "cube_5"), SceneConfig(camera=CAMERAS[camera]),
                         TrialConfig(robot=robot))
    scene, with_robot = sim.observe(0)
    alone = sim.observe_without_robot(scene)
    assert np.array_equal(with_robot.mask, alone.mask)
    assert np.allclose(with_robot.depth, alone.depth, atol=1e-6)


def test_the_jacquard_camera_sees_the_table_at_1_5_m_and_a_5_cm_cube_at_its_scale():
    cam = CAMERAS["jacquard"]
    sim = ObjectSim.open(find_object(resolve_set("shapes"), "cube_5"), SceneConfig(camera=cam),
                         TrialConfig(robot="floating"))
    _, obs = sim.observe(0)
    assert obs.rgb.shape == (1024, 1024, 3) and float(np.median(obs.depth)) == pytest.approx(1.5, abs=1e-3)
    cols = np.flatnonzero(obs.mask.any(axis=0))
    rows = np.flatnonzero(obs.mask.any(axis=1))
    top = float(obs.depth[obs.mask].min())  # the cube's top face
    expected = metres_to_px(0.05, obs.K, top)  # a face-up cube's side at its top face's depth, up to its turn
    assert expected - 2 <= min(len(cols), len(rows)) <= expected * 1.42 + 2


def test_the_jacquard_camera_derivation_recovers_a_known_focal_length(tmp_path):
    import cv2

    from bench.measure.jacquard_camera import measure

    f, z = 1900.0, 1.45
    folder = tmp_path / "abc"
    folder.mkdir()
    depth = np.full((1024, 1024), 1.5, np.float32)
    depth[400:600, 400:600] = z  # the object, where the grasps are
    cv2.imwrite(str(folder / "0_abc_perfect_depth.tiff"), depth)
    cv2.imwrite(str(folder / "0_abc_RGB.png"), np.zeros((1024, 1024, 3), np.uint8))
    cv2.imwrite(str(folder / "0_abc_mask.png"), (depth < 1.5).astype(np.uint8) * 255)
    lines = [f"{450 + 10 * k};{500};0;60;{j * f / z:.2f}" for k, j in enumerate((0.01, 0.02, 0.03, 0.04, 0.06))]
    (folder / "0_abc_grasps.txt").write_text("\n".join(lines) + "\n")
    out = measure(tmp_path)
    assert out["jaws_measured_at"] == "grasp depth" and out["at_grasp_depth"]["f_px"] == pytest.approx(f, abs=1)
    assert out["table_depth_m"] == pytest.approx(1.5)


def test_the_wrist_view_is_resampled_to_the_fixed_cameras_scale():
    from bench.camera import CameraConfig, view_geometry
    from bench.policy import Observation
    from bench.sim.trial.closed_loop import at_fixed_scale

    cam = CameraConfig()
    depth = np.full((320, 320), 0.5, np.float32)  # the table 0.5 m away: 1.4x larger than from 0.7 m
    mask = np.zeros((320, 320), bool)
    mask[140:180, 140:180] = True  # a 40 px square at the centre
    raw = Observation(np.zeros((320, 320, 3), np.uint8), depth, mask, cam.K, np.eye(4))
    out = at_fixed_scale(raw, cam.height)
    fixed = view_geometry(cam.K, np.full((320, 320), cam.height, np.float32))
    assert view_geometry(out.K, out.depth).px_per_m == pytest.approx(fixed.px_per_m)
    side = np.flatnonzero(out.mask.any(axis=0))
    assert len(side) == pytest.approx(40 * 0.5 / 0.7, abs=1.5)


def test_random_appearance_changes_colours_and_textures_only():
    spec = find_object(resolve_set("shapes"), "cube_5")
    views = {}
    for appearance in ("plain", "random"):
        sim = ObjectSim.open(spec, SceneConfig(appearance=appearance), TrialConfig(robot="floating"))
        views[appearance] = [sim.observe(seed)[1] for seed in range(4)]
        # Rendered again after the other scenes: a scene's look is its own, not what came before.
        assert np.array_equal(sim.observe(0)[1].rgb, views[appearance][0].rgb)
    plain, rand = views["plain"], views["random"]
    for p, r in zip(plain, rand):
        assert np.array_equal(p.depth, r.depth) and np.array_equal(p.mask, r.mask)  # the same scene
        assert not np.array_equal(p.rgb, r.rgb)
    assert not np.array_equal(rand[0].rgb[0, 0], rand[1].rgb[0, 0])  # each scene its own table colour
    assert np.array_equal(plain[0].rgb[0, 0], plain[1].rgb[0, 0])

    def table_edges(obs) -> float:
        """The share of table pixels on an edge of the picture: 0 for a flat colour under smooth light."""
        import cv2

        grey = cv2.cvtColor(obs.rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
        table = cv2.erode((~obs.mask).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        return float((np.abs(cv2.Laplacian(grey, cv2.CV_32F)) > 8)[table].mean())

    assert max(table_edges(o) for o in plain) < 0.001
    assert max(table_edges(o) for o in rand) > 0.01  # a pattern on at least one of the tables


def test_plain_appearance_adds_no_textures():
    from bench.sim.scene import build_scene_model

    obj = ObjectSim.open(find_object(resolve_set("shapes"), "cube_5"), SceneConfig(),
                         TrialConfig(robot="floating")).obj
    assert build_scene_model(obj, SceneConfig())[1].ntex == 0
    assert build_scene_model(obj, SceneConfig(appearance="random"))[1].ntex == 2
