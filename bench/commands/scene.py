"""`bench scene`: build, settle, render and write one scene."""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.commands.common import scene_config
from bench.objects.sets import find_object, resolve_set
from bench.results.runs import file_safe
from bench.sim.object_sim import ObjectSim
from bench.sim.observation import write_observation
from bench.sim.scene import SceneConfig


def write_scene(set_name: str, object_id: str, seed: int, out: Path, units: str | None = None,
                cfg: SceneConfig | None = None) -> list[Path]:
    cfg = cfg or SceneConfig()
    sim = ObjectSim.open(find_object(resolve_set(set_name, units), object_id), cfg)
    scene = sim.scene(seed)
    obj = sim.obj
    obs = sim.observe_without_robot(scene)
    extra = {
        "object_set": set_name, "object_id": object_id, "seed": seed, "object_pose": scene.pose_dict(),
        "settled": scene.settled, "settle_time_s": round(scene.settle_time, 3), "drop_attempts": scene.attempts,
        "object": obj.summary(),
    }
    return write_observation(obs, out, f"{seed}_{file_safe(object_id)}", extra, xml=sim.scene_spec.to_xml())


def main(args: argparse.Namespace) -> int:
    paths = write_scene(args.objects, args.object, args.seed, Path(args.out), units=args.units, cfg=scene_config(args))
    for p in paths:
        print(p)
    return 0
