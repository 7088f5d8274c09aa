"""The fixed camera's view of a trial's start, cached (bench.sim.view_cache): a cached view is the
drawn one to the byte, a trial on it gives the drawn trial's record without drawing anything,
and a view of another state, another scene's looks or another depth is another entry."""

import numpy as np
import pytest
from trial_helpers import horizontal_axes, line_across

import bench.sim.trial.state
from bench.grasp import Rectangle
from bench.sim.scene import SceneConfig, make_scene
from bench.sim.stereo import StereoHead
from bench.sim.trial import TrialConfig, TrialEnv
from bench.sim.view_cache import view_key


@pytest.fixture
def box_scene(shapes, tmp_path, monkeypatch):
    """The 4 x 6 x 14 cm box's settled scene, a grasp across it, and its env, on an empty cache."""
    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path))
    box = shapes["box_4x6x14"]
    scene = make_scene(box, 0)
    (short, axis), _ = horizontal_axes(scene, box.extents)
    return TrialEnv(box, SceneConfig(), TrialConfig(robot="floating")), scene, line_across(scene, axis, short + 0.01)


def _same(a, b) -> None:
    for name in ("rgb", "depth", "mask", "K", "cam_pose"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert a.meta == b.meta and list(a.meta) == list(b.meta) and a.geometry == b.geometry


def test_a_cached_view_is_the_drawn_view_and_its_trial_the_drawn_trial(box_scene, tmp_path, monkeypatch):
    env, scene, line = box_scene
    env.reset(scene)
    drawn = env.observe()
    assert not (tmp_path / "views").exists()  # not asked for: nothing kept
    first = env.observe(cached=True)  # drawn and kept
    _same(first, drawn)
    assert len(list((tmp_path / "views").rglob("*.npz"))) == 1
    expected = env.execute([Rectangle.parse(line)], drawn).to_dict()

    def no_drawing(*args, **kwargs):
        raise AssertionError("the view was drawn again")

    monkeypatch.setattr(bench.sim.trial.state, "observe", no_drawing)
    again = TrialEnv(env.obj, SceneConfig(), TrialConfig(robot="floating"))  # another process's env, say
    again.reset(scene)
    read = again.observe(cached=True)
    _same(read, drawn)
    got = again.execute([Rectangle.parse(line)], read).to_dict()
    assert got.pop("timings") and expected.pop("timings") and got == expected and got["success"]


def test_another_state_looks_or_depth_is_another_entry(box_scene, shapes):
    env, scene, _ = box_scene
    env.reset(scene)
    key = view_key(env._model_key, env.data, scene.seed, None)
    assert view_key(env._model_key, env.data, scene.seed, None) == key
    assert view_key(env._model_key, env.data, scene.seed + 1, None) != key  # random looks follow the seed
    assert view_key(env._model_key, env.data, scene.seed, StereoHead(baseline_m=0.05, min_depth_m=0.3)) != key
    env.data.qpos[env.obj_adr] += 1e-9  # moved but not yet through the kinematics: nothing drawn differs
    assert view_key(env._model_key, env.data, scene.seed, None) == key
    import mujoco

    mujoco.mj_kinematics(env.model, env.data)
    assert view_key(env._model_key, env.data, scene.seed, None) != key
    other = TrialEnv(shapes["cylinder_r3_h12"], SceneConfig(), TrialConfig(robot="floating"))
    assert other._model_key != env._model_key


def test_the_view_cache_turned_off_draws_every_view(box_scene, tmp_path, monkeypatch):
    env, scene, _ = box_scene
    monkeypatch.setenv("GRASPBENCH_VIEW_CACHE", "off")
    env.reset(scene)
    env.observe(cached=True)
    assert not (tmp_path / "views").exists()


def test_a_damaged_view_is_drawn_again(box_scene, tmp_path, capsys):
    env, scene, _ = box_scene
    env.reset(scene)
    drawn = env.observe(cached=True)
    (entry,) = (tmp_path / "views").rglob("*.npz")
    entry.write_bytes(entry.read_bytes()[:-100])  # truncated
    _same(env.observe(cached=True), drawn)
    assert "truncated or corrupt" in capsys.readouterr().err
    assert np.array_equal(env.observe(cached=True).depth, drawn.depth)
