import mujoco
import numpy as np
import pytest

from bench.camera import pixel_to_world, world_to_pixel
from bench.sim.observation import observe, place_object
from bench.sim.robot import ROBOTS
from bench.sim.scene import SceneConfig, build_scene_model, make_scene
from bench.sim.trial import TrialConfig, TrialEnv


def _render(obj, seed, cfg=None):
    cfg = cfg or SceneConfig()
    _, model = build_scene_model(obj, cfg)
    scene = make_scene(obj, seed, cfg, model)
    data = mujoco.MjData(model)
    place_object(model, data, scene)
    return scene, observe(model, data, cfg)


def test_depth_is_metric_z_depth(shapes):
    cube = shapes["cube_5"]  # 5 cm: whatever face it lands on, the top is 5 cm up
    scene, obs = _render(cube, seed=1)
    assert scene.settled
    u, v, _ = world_to_pixel(scene.object_pos + [0, 0, 0.025], obs.K, obs.cam_pose)
    top = obs.depth[int(round(v)), int(round(u))]
    cam_h = SceneConfig().camera.height
    assert abs(top - (cam_h - 0.05)) < 1e-3
    assert abs(obs.depth[2, 2] - cam_h) < 1e-3  # the table, away from the object
    # a pixel back-projected with its depth lands on the object's top face
    p = pixel_to_world(u, v, top, obs.K, obs.cam_pose)
    assert abs(p[2] - 0.05) < 1e-3


def test_depth_reads_box_height_off_axis(shapes):
    box = shapes["wide_box_14x14x5"]  # lands on its 14x14 face: top at 5 cm
    scene, obs = _render(box, seed=2)
    assert abs(scene.object_pos[2] - 0.025) < 2e-3
    vals = obs.depth[obs.mask]
    assert abs(np.median(vals) - (SceneConfig().camera.height - 0.05)) < 1e-3


def test_mask_covers_exactly_the_object(shapes):
    for name in ("cube_5", "cylinder_r3_h12", "disc_r4_h2"):
        _, obs = _render(shapes[name], seed=3)
        table = SceneConfig().camera.height
        above_table = obs.depth < table - 1e-4
        assert obs.mask.sum() > 100
        assert np.array_equal(obs.mask, above_table), name  # same pass: no pixel disagrees
        assert obs.rgb.dtype == np.uint8 and obs.depth.dtype == np.float32


def test_scenes_are_deterministic_per_seed(shapes):
    obj = shapes["cylinder_r3_h12"]
    a, b, c = make_scene(obj, 7), make_scene(obj, 7), make_scene(obj, 8)
    np.testing.assert_array_equal(a.object_pos, b.object_pos)
    np.testing.assert_array_equal(a.object_quat, b.object_quat)
    assert not np.allclose(a.object_pos, c.object_pos)


def test_the_robot_is_out_of_view_when_observing(shapes):
    obj = shapes["box_4x6x14"]
    scene, alone = _render(obj, seed=0)
    for robot in ROBOTS:
        env = TrialEnv(obj, SceneConfig(), TrialConfig(robot=robot))
        env.reset(scene)
        obs = env.observe()
        np.testing.assert_allclose(obs.depth, alone.depth, atol=1e-5)
        assert np.array_equal(obs.mask, alone.mask)


def test_cached_models_are_read_without_building_their_specs(shapes, monkeypatch):
    """A model in the model cache is read as it is: building its spec (the meshes copied into
    an MjSpec, 5-10 ms an object) happens only on a miss."""
    import bench.sim.scene as scene_module
    import bench.sim.trial.state as state_module
    from bench.sim.scene import scene_model

    obj = shapes["box_4x6x14"]
    first = TrialEnv(obj, SceneConfig(), TrialConfig()).model  # compiled, or already cached
    alone = scene_model(obj, SceneConfig())

    def no_spec(*args, **kwargs):
        raise AssertionError("a spec was built for a cached model")

    monkeypatch.setattr(scene_module, "scene_spec", no_spec)
    monkeypatch.setattr(state_module, "scene_spec", no_spec)
    again = TrialEnv(obj, SceneConfig(), TrialConfig()).model
    assert (again.nbody, again.ngeom, again.nmeshvert) == (first.nbody, first.ngeom, first.nmeshvert)
    assert scene_model(obj, SceneConfig()).nmeshvert == alone.nmeshvert


def _fresh_renderers() -> None:
    """Close the shared renderers: the next render binds its model afresh (a new scene and context)."""
    import bench.sim.render as render

    for r in render._SHARED.values():
        r.close()
    render._SHARED.clear()


def test_a_frame_whose_scene_fills_up_is_drawn_whole(shapes, monkeypatch):
    """The renderer's scene is sized to the model; one too small (here room for one geom)
    is made larger and the frame drawn again, so no geom is dropped from the image."""
    import bench.sim.render as render

    obj = shapes["box_4x6x14"]
    scene, whole = _render(obj, seed=0)
    monkeypatch.setattr(render, "_scene_room", lambda model: 1)

    _fresh_renderers()
    try:
        _, again = _render(obj, seed=0)
    finally:
        _fresh_renderers()
    assert again.mask.sum() > 100
    np.testing.assert_array_equal(again.depth, whole.depth)
    np.testing.assert_array_equal(again.rgb, whole.rgb)


def test_the_render_context_leaves_out_only_the_never_drawn_hulls(shapes, monkeypatch):
    """The context is made from a copy whose collision-only meshes (group 3) are empty; the
    frame is the one a context holding every mesh draws, to the byte, and the model drawn is unchanged."""
    import bench.sim.render as render
    from bench.sim.scene import HULL_GROUP

    obj = shapes["box_4x6x14"]
    _, model = build_scene_model(obj, SceneConfig())
    stripped = render._drawn_meshes_only(model)
    hull_meshes = model.geom_dataid[(model.geom_type == mujoco.mjtGeom.mjGEOM_MESH) & (model.geom_group == HULL_GROUP)]
    assert stripped is not model and hull_meshes.size > 0
    assert (stripped.mesh_facenum[hull_meshes] == 0).all() and (model.mesh_facenum[hull_meshes] > 0).all()
    drawn = np.setdiff1d(np.arange(model.nmesh), hull_meshes)
    np.testing.assert_array_equal(stripped.mesh_facenum[drawn], model.mesh_facenum[drawn])

    _fresh_renderers()
    try:
        scene, lean = _render(obj, seed=3)
        monkeypatch.setattr(render, "_drawn_meshes_only", lambda m: m)  # every mesh uploaded
        _fresh_renderers()
        _, whole = _render(obj, seed=3)
    finally:
        _fresh_renderers()
    assert lean.mask.sum() > 100
    for a, b in ((lean.rgb, whole.rgb), (lean.depth, whole.depth), (lean.mask, whole.mask)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_every_ycb_object_settles_without_warnings():
    """The benchmark's own 78 x 5 YCB scenes (bench run's scene seeds): at most 1% never come to
    rest (they are skipped and listed), and every settled one stays at rest without a warning."""
    from bench.objects.asset import build_object
    from bench.objects.sets import resolve_set
    from bench.sim.scene import UnsettledScene, scene_seed, warnings_raised

    cfg = SceneConfig()
    unsettled, scenes = 0, 0
    for spec in resolve_set("ycb"):
        obj = build_object(spec)
        _, model = build_scene_model(obj, cfg)
        for pose in range(5):
            seed = scene_seed(0, spec.id, pose)
            scenes += 1
            try:
                scene = make_scene(obj, seed, cfg, model)  # raises on any MuJoCo warning
            except UnsettledScene:  # reported and skipped by runs; must stay rare
                unsettled += 1
                continue
            data = mujoco.MjData(model)
            place_object(model, data, scene)
            mujoco.mj_step(model, data, nstep=50)
            assert not warnings_raised(data), spec.id
            assert np.linalg.norm(data.qvel[:3]) < 0.05, f"{spec.id} pose {pose} is not at rest"
    assert unsettled <= 0.01 * scenes, f"{unsettled} of {scenes} scenes never settled"
