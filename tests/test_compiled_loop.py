"""The compiled per-step loop (bench/sim/trial/steploop.c) against the Python loop it stands in
for (TrialState._run_python, the reference): the same trial records for every way a trial ends,
on both robots and in a pile, and MuJoCo's fatal errors as the exception the binding raises."""

import ctypes
import shutil
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from trial_helpers import horizontal_axes, line_across

from bench.grasp import Rectangle
from bench.sim.scene import SceneConfig, make_scene
from bench.sim.trial import TrialConfig, TrialEnv, compiled

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler: trials run the Python loop")


def _record(env: TrialEnv, scene, grasps, use_compiled: bool) -> dict:
    env.use_compiled = use_compiled
    env.reset(scene)
    result = env.execute(grasps, env.observe())
    return {k: v for k, v in result.to_dict().items() if k != "timings"}


def _both(env: TrialEnv, scene, grasps, monkeypatch) -> dict:
    """One trial with each loop; the compiled one must not fall back to the Python loop."""
    reference = _record(env, scene, grasps, False)

    def no_python(*_):
        raise AssertionError("the compiled loop fell back to the Python loop")

    with monkeypatch.context() as patch:
        patch.setattr(env, "_run_python", no_python)
        fast = _record(env, scene, grasps, True)
    assert fast == reference
    return fast


def test_the_library_builds_here():
    assert compiled.library() is not None


def _box(shapes):
    box = shapes["box_4x6x14"]
    scene = make_scene(box, 0)
    (short, short_axis), (long, long_axis) = horizontal_axes(scene, box.extents)
    return box, scene, short, short_axis, long, long_axis


@pytest.mark.parametrize("robot", ["floating", "ur5"])
def test_success_collision_and_empty_are_the_same_records(shapes, robot, monkeypatch):
    box, scene, short, axis, long, long_axis = _box(shapes)
    env = TrialEnv(box, SceneConfig(), TrialConfig(robot=robot))
    beside = axis * (short / 2 + 0.05)
    cases = {"success": line_across(scene, axis, short + 0.01),
             "collision": line_across(scene, long_axis, 0.10),  # across the 14 cm side: the fingers land on it
             "empty": line_across(scene, long_axis, 0.04, offset=beside)}
    for expected, line in cases.items():
        out = _both(env, scene, [Rectangle.parse(line)], monkeypatch)
        assert (out["reason"] or "success") == expected, out


def test_slipped_dropped_and_missed_drop_are_the_same_records(shapes, monkeypatch):
    bar = shapes["heavy_bar_40"]
    scene = make_scene(bar, 0)
    (short, axis), _ = horizontal_axes(scene, bar.extents)
    grasp = [Rectangle.parse(line_across(scene, axis, short + 0.015))]
    gripper = TrialConfig().gripper
    configs = {"slipped": TrialConfig(robot="floating", gripper=replace(gripper, squeeze=10.0)),
               "dropped": TrialConfig(robot="floating", t_move=0.15, gripper=replace(gripper, squeeze=40.0)),
               "missed_drop": TrialConfig(robot="floating", drop_points=((0.0, 0.7),))}
    for expected, cfg in configs.items():
        out = _both(TrialEnv(bar, SceneConfig(), cfg), scene, grasp, monkeypatch)
        assert out["reason"] == expected, out
        assert out["lost_at"] is not None or expected == "missed_drop"


def test_a_penetration_past_the_bound_is_the_same_sim_error(shapes, monkeypatch):
    box, scene, short, axis, _, _ = _box(shapes)
    env = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating", max_penetration=1e-6))
    out = _both(env, scene, [Rectangle.parse(line_across(scene, axis, short + 0.01))], monkeypatch)
    assert out["reason"] == "sim_error" and out["detail"].startswith("penetration "), out


def test_a_pile_is_played_the_same(shapes, monkeypatch):
    """Clutter: the first-touch watch runs in the compiled loop too, and every attempt of a
    scene is the same record."""
    from test_clutter import TopInstance, _clutter_run_config, _pile

    from bench.engine.clutter import play_scene
    from bench.sim.trial.clutter import ClutterTrialEnv

    objs, cfg, model, scene = _pile(shapes, ["cube_5", "cylinder_r3_h12", "disc_r4_h2"])
    run = _clutter_run_config()
    records = []
    for use in (False, True):
        env = ClutterTrialEnv(objs, cfg, run.trial, alone_model=model)
        env.use_compiled = use
        record, _ = play_scene(run, env, scene, model, TopInstance(), 0)
        records.append(record)
    strip = [[{k: v for k, v in a.items() if k != "timings"} for a in r["attempts"]] for r in records]
    assert strip[0] == strip[1] and len(strip[0]) >= 1
    assert any(a["touched_first"] is not None for a in records[1]["attempts"])  # the watch saw a touch


def test_a_fatal_mujoco_error_comes_back_as_the_bindings_exception():
    """MuJoCo's mju_error inside the C loop (an arena too small for the contacts) is the
    FatalError the binding raises for mj_step, not a crashed process."""
    boxes = "".join(f'<body pos="0 0 {0.1 * i + 0.05}"><freejoint/><geom type="box" size=".05 .05 .05"/></body>'
                    for i in range(3))
    xml = (f'<mujoco><size memory="3K"/><worldbody><geom type="plane" size="1 1 .1"/>{boxes}</worldbody>'
           '<sensor><contact data="found dist" reduce="mindist" num="1"/></sensor></mujoco>')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    goals = np.zeros((200, 0))
    s = compiled.StepLoop()
    s.nsteps, s.dt, s.found_adr, s.dist_adr, s.max_penetration = 200, model.opt.timestep, 0, 1, 1.0
    s.goals = compiled.pointer(np.ascontiguousarray(goals), compiled.c_double_p)
    flags = np.zeros(model.ngeom, np.uint8)
    s.is_obj = s.is_robot = compiled.pointer(flags, compiled.c_uchar_p)
    assert compiled.library().gb_run_steps(model._address, data._address, ctypes.byref(s)) == 1
    assert b"out of memory" in s.error
    with pytest.raises(mujoco.FatalError):  # what the binding gives for the same model
        mujoco.mj_step(model, mujoco.MjData(model), nstep=200)


def test_without_a_working_compiler_trials_run_the_python_loop_after_one_warning(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(compiled, "_LOADED", False)
    monkeypatch.setenv("GRASPBENCH_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "/bin/false")  # a compiler that fails
    assert compiled.library() is None and compiled.library() is None
    err = capsys.readouterr().err
    assert err.count("the compiled trial loop is unavailable") == 1 and "/bin/false failed" in err
    assert not list(tmp_path.rglob("*.so"))  # nothing half-built is left in the cache
