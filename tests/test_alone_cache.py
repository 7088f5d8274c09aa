"""The robot-free copy's course, cached (bench.sim.alone_cache): a trial that reads the copy's
pose from the cache gives the record a trial that steps the copy gives, the pose it reads is the
stepped pose to the bit, and a copy that a nudge moved is stepped, never read."""

from dataclasses import replace

from trial_helpers import horizontal_axes, line_across

from bench.grasp import Rectangle
from bench.sim.scene import SceneConfig, make_scene
from bench.sim.trial import TrialConfig, TrialEnv


def _record(env: TrialEnv, scene, line: str) -> dict:
    env.reset(scene)
    result = env.execute([Rectangle.parse(line)], env.observe())
    return {k: v for k, v in result.to_dict().items() if k != "timings"}


def _box_grasp(shapes, tmp_path, monkeypatch):
    """The 4 x 6 x 14 cm box's settled scene and a grasp across it that succeeds, on an empty cache."""
    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path))
    box = shapes["box_4x6x14"]
    scene = make_scene(box, 0)
    (short, axis), _ = horizontal_axes(scene, box.extents)
    return box, scene, line_across(scene, axis, short + 0.01)


def test_a_cached_pose_gives_the_record_stepping_gives(shapes, tmp_path, monkeypatch):
    box, scene, line = _box_grasp(shapes, tmp_path, monkeypatch)
    env = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating"))
    monkeypatch.setenv("GRASPBENCH_ALONE_CACHE", "off")
    stepped = _record(env, scene, line)
    assert env._alone.time > 0 and not (tmp_path / "alone").exists()
    monkeypatch.delenv("GRASPBENCH_ALONE_CACHE")
    first = _record(env, scene, line)  # steps the copy and stores its pose
    assert env._alone.time > 0
    again = _record(env, scene, line)  # reads it: the copy is not stepped, nor even placed
    assert not env._alone_placed
    assert stepped["success"] and first == stepped and again == stepped

    def unread_model():
        raise AssertionError("the robot-free model was read")

    fresh = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating"), alone_model=unread_model)
    assert _record(fresh, scene, line) == stepped  # a run on cached poses never reads the model
    assert len(list((tmp_path / "alone").rglob("*.json"))) == 1


def test_the_cached_pose_is_the_stepped_pose_to_the_bit(shapes, tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path))
    obj = shapes["cylinder_r3_h12"]
    scene = make_scene(obj, 1)
    env = TrialEnv(obj, SceneConfig(), TrialConfig(robot="floating"))

    def pose_after(seconds: float) -> bytes:
        env.reset(scene)
        env.sim_time = seconds
        pos, quat = env._alone_pose()
        return pos.tobytes() + quat.tobytes()

    monkeypatch.setenv("GRASPBENCH_ALONE_CACHE", "off")
    stepped = {t: pose_after(t) for t in (0.5, 1.1)}
    monkeypatch.delenv("GRASPBENCH_ALONE_CACHE")
    for t, expected in stepped.items():
        assert pose_after(t) == expected  # stored
        assert pose_after(t) == expected and not env._alone_placed  # read: the copy is not even placed
    assert len(list((tmp_path / "alone").rglob("*.json"))) == 2  # one per step count


def test_a_nudged_copy_is_stepped_not_read(shapes, tmp_path, monkeypatch):
    box, scene, line = _box_grasp(shapes, tmp_path, monkeypatch)
    plain = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating"))
    _record(plain, scene, line)  # the unmoved scene's entry exists
    nudged = TrialEnv(box, SceneConfig(), replace(TrialConfig(robot="floating"), nudge="push"))
    out = _record(nudged, scene, line)
    assert out["nudge"]["kind"] == "push" and nudged._alone.time > 0  # stepped from the moved pose
