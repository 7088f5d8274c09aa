"""`bench scene`: build, settle, render and write one scene."""

from __future__ import annotations

from pathlib import Path

import mujoco

from bench.objects.asset import build_object
from bench.objects.sets import find_object, resolve_set
from bench.sim.observation import observe, place_object, write_observation
from bench.results.summary import file_safe
from bench.sim.scene import SceneConfig, build_scene_model, make_scene


def write_scene(set_name: str, object_id: str, seed: int, out: Path, units: str | None = None,
                cfg: SceneConfig | None = None) -> list[Path]:
    cfg = cfg or SceneConfig()
    obj = build_object(find_object(resolve_set(set_name, units), object_id))
    spec, model = build_scene_model(obj, cfg)
    scene = make_scene(obj, seed, cfg, model)
    data = mujoco.MjData(model)
    place_object(model, data, scene)
    obs = observe(model, data, cfg)
    extra = {
        "object_set": set_name, "object_id": object_id, "seed": seed, "object_pose": scene.pose_dict(),
        "settled": scene.settled, "settle_time_s": round(scene.settle_time, 3), "drop_attempts": scene.attempts,
        "object": obj.summary(),
    }
    return write_observation(obs, out, f"{seed}_{file_safe(object_id)}", extra, xml=spec.to_xml())
