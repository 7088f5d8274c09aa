"""The robots a trial can use and the parallel-jaw gripper they carry.

ROBOTS is the registry: a name (`--robot`, TrialConfig.robot) to the robot's class, by
import path, so that reading the names (the command line does) imports no MuJoCo.
"""

from __future__ import annotations

import importlib

ROBOTS: dict[str, str] = {
    "ur5": "bench.sim.robot.ur5:UR5",
    "floating": "bench.sim.robot.floating:FloatingGripper",
}


def make_robot(name: str):
    """A new robot of the registered kind `name`."""
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r} (known: {', '.join(ROBOTS)})")
    module, _, cls = ROBOTS[name].partition(":")
    return getattr(importlib.import_module(module), cls)()
