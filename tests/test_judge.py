"""The judge, second pass: contact profiles, the squeeze's time step, the gripper's opening
speed, judging at rest, folded grasps, and old run folders kept apart from new physics."""

import json

import mujoco
import numpy as np
import pytest
from trial_helpers import horizontal_axes, line_across

from bench.cli import main
from bench.engine.given_grasp import run_given_grasp
from bench.grasp import Rectangle
from bench.sim.physics import PAD_FRICTION, PHYSICS_PROFILES, TABLE_FRICTION, physics_from_record
from bench.sim.scene import FINGER_GEOMS, SceneConfig, make_scene
from bench.sim.trial import TrialConfig, TrialEnv


def _env(shapes, physics: str = "padded", **trial) -> tuple[TrialEnv, object]:
    box = shapes["box_4x6x14"]
    cfg = SceneConfig(physics=PHYSICS_PROFILES[physics])
    env = TrialEnv(box, cfg, TrialConfig(robot="floating", **trial))
    return env, make_scene(box, 0, cfg)


def _geom(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def test_padded_fingers_have_pad_friction_and_torsion_and_the_table_its_own(shapes):
    env, _ = _env(shapes)
    m = env.model
    for name in FINGER_GEOMS:
        g = _geom(m, name)
        assert m.geom_condim[g] == 4 and m.geom_priority[g] == 1
        assert m.geom_friction[g][0] == pytest.approx(PAD_FRICTION)
        assert m.geom_friction[g][1] == pytest.approx(PAD_FRICTION * 0.25 * env.cfg.gripper.jaw)  # mu N L / 4
    table = _geom(m, "table")
    assert m.geom_friction[table][0] == pytest.approx(TABLE_FRICTION) and m.geom_priority[table] == 1
    hull = next(iter(env.obj_geoms - {_geom(m, "object_visual")}))
    assert m.geom_friction[hull][0] == pytest.approx(0.25) and m.geom_priority[hull] == 0


def test_jacquard_sgt_is_one_friction_everywhere_without_torsion(shapes):
    env, _ = _env(shapes, "jacquard-sgt")
    m = env.model
    colliding = [g for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert {tuple(np.round(m.geom_friction[g], 6)) for g in colliding} == {(0.25, 0.0, 0.0)}
    assert set(m.geom_condim[colliding].tolist()) == {3} and set(m.geom_priority[colliding].tolist()) == {0}


def test_friction_option_sets_every_sliding_coefficient_of_the_profile():
    padded = PHYSICS_PROFILES["padded"].with_friction(0.7)
    assert (padded.friction, padded.pad_friction, padded.table_friction, padded.pad_torsion) == (0.7, 0.7, 0.7, True)
    sgt = PHYSICS_PROFILES["jacquard-sgt"].with_friction(0.7)
    assert (sgt.friction, sgt.pad_friction, sgt.table_friction) == (0.7, None, None)


def test_a_record_made_before_the_profiles_reads_as_the_physics_it_ran():
    old = {"timestep": 0.001, "cone": "elliptic", "impratio": 10.0, "noslip_iterations": 5, "integrator": "implicitfast",
           "friction": 0.25, "solref": [0.002, 1.0], "solimp": [0.95, 0.99, 0.001, 0.5, 2.0]}
    physics = physics_from_record(old)
    assert physics.squeeze_timestep == 0.001 and physics.pad_friction is None and physics.table_friction is None
    assert not physics.pad_torsion


def test_the_squeeze_steps_at_half_a_millisecond_and_the_next_trial_starts_at_one(shapes):
    env, scene = _env(shapes)
    short, axis = horizontal_axes(scene, shapes["box_4x6x14"].extents)[0]
    seen = []
    env.on_step = lambda e: seen.append(e.model.opt.timestep)
    env.reset(scene)
    result = env.execute([Rectangle.parse(line_across(scene, axis, short + 0.01))], env.observe())
    assert result.success
    assert seen[0] == pytest.approx(0.001) and seen[-1] == pytest.approx(0.0005)
    env.reset(scene)
    assert env.model.opt.timestep == pytest.approx(0.001)


def test_the_fingers_open_at_the_closing_speed(shapes):
    env, scene = _env(shapes)
    env.reset(scene)
    half = env.cfg.gripper.max_opening / 2
    env.drive.lock(env.data, 0.01)
    env._run([env.target], 0.05)
    env.drive.release(env.data)
    env._run([env.target], 0.1)  # 0.1 s at 0.125 m/s per finger: 12.5 mm further out, not the stroke
    opened = float(env.data.qpos[env.grip.finger_qpos[0]])
    assert opened == pytest.approx(0.01 + 0.1 * env.cfg.gripper.close_speed, abs=0.002) and opened < half


def test_a_resting_object_is_judged_at_once_and_a_rolling_one_waits(shapes):
    env, scene = _env(shapes)
    env.reset(scene)
    t0 = env.sim_time
    assert env.wait_until_at_rest(3.0) and env.sim_time - t0 < 0.5
    env.data.qvel[env.model.jnt_dofadr[0]: env.model.jnt_dofadr[0] + 2] = (0.0, 0.8)  # the box slides off
    mujoco.mj_forward(env.model, env.data)
    t0 = env.sim_time
    assert not env.wait_until_at_rest(0.3) and env.sim_time - t0 == pytest.approx(0.3, abs=0.06)


def test_a_grasp_is_folded_before_it_is_executed(shapes):
    box = shapes["box_4x6x14"]
    scene = make_scene(box, 0)
    short, axis = horizontal_axes(scene, box.extents)[0]
    line = line_across(scene, axis, short + 0.01)
    rect = Rectangle.parse(line)
    turned = Rectangle(rect.x, rect.y, rect.theta_deg + 180.0, rect.opening, rect.jaw)
    a = run_given_grasp("shapes", "box_4x6x14", 0, line, robot="ur5")
    b = run_given_grasp("shapes", "box_4x6x14", 0, turned.line(), robot="ur5")
    assert -90 < b["image_grasp"]["theta_deg"] <= 90
    assert b["image_grasp"]["theta_deg"] == pytest.approx(a["image_grasp"]["theta_deg"], abs=0.01)
    assert b["world_grasp"] == a["world_grasp"] and b["success"] == a["success"]


def test_an_old_run_folder_is_not_extended_under_new_physics(shapes, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "--policy", "centroid", "--objects", "shapes", "--limit", "1", "--poses", "1", "--robot", "floating",
            "--workers", "0", "--out", str(out)]
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    for key in ("squeeze_timestep", "pad_friction", "pad_torsion", "table_friction"):
        del config["scene"]["physics"][key]  # as a folder made before the profiles holds it
    del config["trial"]["rest_time_cap"]
    (out / "config.json").write_text(json.dumps(config))
    assert main([*args[:-2], "--out", str(out)]) == 2  # the same command, on the old folder
    assert "another config" in capsys.readouterr().err


def test_bench_trial_takes_the_legacy_profile(capsys):
    assert main(["trial", "--objects", "shapes", "--object", "cube_5", "--grasp", "160;160;0;40;11",
                 "--physics", "jacquard-sgt", "--robot", "floating"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["physics"]["pad_friction"] is None and out["physics"]["friction"] == 0.25


def test_the_physics_limit_recorder_replays_both_time_steps_exactly(tmp_path, monkeypatch):
    """make perf replays a run's mj_step calls alone, in C (and in Python without the compiled
    library); the squeeze's step must replay as it ran."""
    from bench.engine.benchmark import RunConfig, run_benchmark
    from bench.execution import ExecConfig
    from bench.measure.perf import recording, replay, robot_free

    monkeypatch.setenv("GRASPBENCH_ALONE_CACHE", "off")  # the robot-free copy is stepped: on the tape
    with recording() as tape:
        run_benchmark(RunConfig(policy="centroid", objects="shapes", limit=1, poses=1, robot="floating"),
                      tmp_path / "run", execution=ExecConfig(workers=0), show_progress=False)
    assert {s.timestep for s in tape.segments} == {0.001, 0.0005}
    _, exact, steps = replay(tape)
    # the copy's steps are left out: a timed run after the recording one reads its poses
    trial_steps = sum(sum(s.nsteps) for s in tape.segments if not robot_free(s))
    assert exact == 1.0 and steps == trial_steps > 1000 and any(robot_free(s) for s in tape.segments)
    from bench.sim.trial import compiled

    monkeypatch.setattr(compiled, "library", lambda: None)  # the Python loop replays the same steps as exactly
    assert replay(tape)[1:] == (1.0, steps)
