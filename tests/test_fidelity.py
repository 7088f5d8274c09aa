"""Trial fidelity: what a real rigid parallel-jaw gripper fails must fail (real physics,
through `bench trial`'s and `bench run`'s code paths)."""

import json

import mujoco
import numpy as np
import pytest
import trimesh
from trial_helpers import horizontal_axes, line_across

from bench.engine.given_grasp import run_given_grasp
from bench.grasp import Rectangle
from bench.sim.robot import ROBOTS
from bench.sim.scene import SceneConfig, UnsettledScene, make_scene
from bench.sim.trial import TrialConfig, TrialEnv, choose_drop_point


def _box(shapes, seed=0):
    box = shapes["box_4x6x14"]
    scene = make_scene(box, seed)
    (short, short_axis), (long, long_axis) = horizontal_axes(scene, box.extents)
    return box, scene, short, short_axis, long_axis


@pytest.mark.parametrize("robot", ROBOTS)
def test_an_opening_narrower_than_the_box_by_more_than_the_margin_fails(shapes, robot):
    _, scene, short, axis, _ = _box(shapes)
    margin = TrialConfig().gripper.opening_margin
    out = run_given_grasp("shapes", "box_4x6x14", 0, line_across(scene, axis, short - margin - 0.004), robot=robot)
    assert not out["success"] and out["reason"] == "collision", out


@pytest.mark.parametrize("robot", ROBOTS)
def test_fingers_landing_on_the_top_face_fail(shapes, robot):
    """The issue's case: a 4.06 cm opening across the 6 cm side puts the fingers on the box."""
    out = run_given_grasp("shapes", "box_4x6x14", 0, "127.73;160.04;-120.09;22.72;11.36", robot=robot)
    assert not out["success"] and out["reason"] == "collision", out


def test_the_squeeze_is_the_datasheet_force_per_finger(shapes):
    box, scene, short, axis, _ = _box(shapes)
    env = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating", stop_after_lift=True))
    env.reset(scene)
    obs = env.observe()
    result = env.execute([Rectangle.parse(line_across(scene, axis, short + 0.01))], obs)
    assert result.success
    left = 0.0
    for i in range(env.data.ncon):  # still squeezing at the top of the lift
        c = env.data.contact[i]
        if env.grip.finger_geoms[0] in (c.geom1, c.geom2) and (c.geom1 in env.obj_geoms or c.geom2 in env.obj_geoms):
            f = np.zeros(6)
            mujoco.mj_contactForce(env.model, env.data, i, f)
            left += f[0]
    assert left == pytest.approx(TrialConfig().gripper.squeeze, rel=0.15)


def test_fingers_never_open_while_holding(shapes):
    box, scene, short, axis, _ = _box(shapes)
    env = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating"))
    env.reset(scene)
    obs = env.observe()
    openings: list[tuple[str, float]] = []
    # At every step (an on_step hook runs the Python loop, whose records the compiled loop's equal:
    # tests/test_compiled_loop.py).
    env.on_step = lambda e: openings.append((e._phase_name, e.grip.opening(e.data)))
    assert env.execute([Rectangle.parse(line_across(scene, axis, short + 0.01))], obs).success
    held = [o for phase, o in openings if phase in ("close", "lift", "move")]
    assert len(held) > 1000
    assert max(np.diff(held)) < 0.0011 * 2  # only inwards, beyond the 1 mm backlash per finger


def test_an_off_centre_grasp_on_a_heavy_bar_fails_and_the_centred_one_succeeds(shapes):
    bar = shapes["heavy_bar_40"]
    assert bar.mass.mass == pytest.approx(1.5) and bar.mass.source == "declared"
    centre = end = 0
    for seed in range(3):
        scene = make_scene(bar, seed)
        (short, axis), (long, long_axis) = horizontal_axes(scene, bar.extents)
        for off in (0.0, long / 2 - 0.04):
            out = run_given_grasp("shapes", "heavy_bar_40", seed, line_across(scene, axis, short + 0.015, offset=long_axis * off),
                                  robot="floating")
            if off == 0.0:
                centre += out["success"]
            else:
                end += out["success"]
    assert centre == 3 and end == 0, (centre, end)


def test_a_long_light_object_held_near_one_end_counts_as_held(shapes):
    """The issue's case: the 30 cm bar held 10 cm from its centre is held through lift and move."""
    out = run_given_grasp("shapes", "long_bar_30", 0, "100.35;168.38;-109.68;25.37;11.28", robot="floating")
    assert out["reason"] not in ("slipped", "dropped"), out
    assert out["lost_at"] is None and out["object_rise_m"] > 0.15


def test_an_object_that_loses_its_fingers_during_the_move_is_dropped(shapes):
    box, scene, short, axis, _ = _box(shapes)
    env = TrialEnv(box, SceneConfig(), TrialConfig(robot="floating"))
    env.reset(scene)
    obs = env.observe()

    def let_go_after_the_lift(phase: str) -> None:
        if phase == "lift":
            env.drive.release(env.data)  # the fingers open as the move starts

    result = env.execute([Rectangle.parse(line_across(scene, axis, short + 0.01))], obs, on_phase=let_go_after_the_lift)
    assert result.reason == "dropped", result
    assert result.lost_at["phase"] == "move" and "finger lost the object" in result.lost_at["why"]
    assert result.lost_at["t_s"] < 0.2  # seen when it happened, not at the end of the move


def test_the_carry_distance_is_at_least_25_cm_for_every_scene_of_a_set(shapes):
    cfg = TrialConfig()
    for obj in shapes.values():
        for seed in range(3):
            scene = make_scene(obj, seed)
            drop = choose_drop_point(scene.object_pos[:2], cfg.drop_points)
            assert np.hypot(*(drop - scene.object_pos[:2])) >= 0.25


def test_no_scene_is_observed_unsettled(shapes, tmp_path):
    from bench.engine.benchmark import RunConfig, run_benchmark

    for seed in range(3):
        assert make_scene(shapes["cylinder_r3_h12"], seed).settled
    never = SceneConfig(settle_time_cap=0.02, max_drop_attempts=2)  # no object rests within 20 ms of a drop
    with pytest.raises(UnsettledScene, match="no rest in 2 drops"):
        make_scene(shapes["cube_5"], 0, never)
    summary = run_benchmark(RunConfig(policy="centroid", objects="shapes", poses=1, limit=1, robot="floating",
                                      scene=never), tmp_path / "run", show_progress=False)
    assert summary["trials"] == 0 and len(summary["unsettled_scenes"]) == 1


def test_units_m_keeps_a_folder_mesh_at_its_size_in_trial_and_run(tmp_path):
    from bench.engine.benchmark import RunConfig, run_benchmark

    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box(extents=(0.05, 0.06, 0.12)).export(folder / "carton.stl")
    out = run_given_grasp(str(folder), "carton.stl", 0, "160;160;0;60;11", robot="floating", units="m")
    resting_height = out["object_pose"]["pos"][2] * 2  # centre height x 2: the vertical extent
    assert min(abs(resting_height - e) for e in (0.05, 0.06, 0.12)) < 0.003
    summary = run_benchmark(RunConfig(policy="centroid", objects=str(folder), units="m", poses=1, robot="floating"),
                            tmp_path / "run", show_progress=False)
    row = json.loads((tmp_path / "run" / "trials.jsonl").read_text().splitlines()[0])
    assert summary["config"]["units"] == "m"
    assert min(abs(row["object_pose"]["pos"][2] * 2 - e) for e in (0.05, 0.06, 0.12)) < 0.003


def test_friction_is_honoured_and_recorded(shapes):
    from bench.cli import main

    low = SceneConfig(physics=SceneConfig().physics.with_friction(0.02))
    _, scene, short, axis, _ = _box(shapes)
    out = run_given_grasp("shapes", "heavy_bar_40", 0, line_across(make_scene(shapes["heavy_bar_40"], 0, low),
                          horizontal_axes(make_scene(shapes["heavy_bar_40"], 0, low), shapes["heavy_bar_40"].extents)[0][1],
                          0.05), robot="floating", scene_cfg=low)
    physics = out["physics"]
    assert physics["friction"] == physics["pad_friction"] == physics["table_friction"] == 0.02
    assert out["reason"] == "slipped"  # 1.5 kg in a 0.02 x 250 N grip slides out
    assert main(["trial", "--objects", "shapes", "--object", "cube_5", "--grasp", "160;160;0;40;11", "--friction", "0.5",
                 "--robot", "floating"]) == 0


def test_bench_compare_prints_the_exact_mcnemar_p_value(tmp_path, capsys):
    from bench.cli import main

    for name, outcomes in (("a", [1] * 10 + [0] * 2 + [1] * 3), ("b", [0] * 10 + [1] * 2 + [1] * 3)):
        d = tmp_path / name
        d.mkdir()
        rows = [{"object": f"o{i % 5}", "pose": i // 5, "scene_seed": i, "policy": name, "robot": "ur5",
                 "success": bool(s), "reason": None if s else "empty"} for i, s in enumerate(outcomes)]
        (d / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    assert "p = 0.03857" in capsys.readouterr().out  # b=10, c=2: 2 * P[Bin(12, 0.5) <= 2] = 0.03857
