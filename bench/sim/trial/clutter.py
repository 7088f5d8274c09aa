"""A trial in a scene of several objects (bench.sim.clutter): the single-object trial's phases
and checks, with the objects they look at chosen as the trial goes.

- Before the close, every object counts as "the object" for the approach guard (a finger
  driven into any object is a collision), and the object nearest the grasp point is the one
  the shift check follows (pushed more than `collision_shift` before closing: a collision).
- At the end of the close, the trial narrows to the objects the fingers touch: the one both
  fingers touch (else the left finger's, else the right's) is followed through the lift, the
  move and the drop, and the others held with it are part of the grip (a double pick). Other
  objects may be brushed during the lift: only the table, after clearing it, is a slip.
- `first_touch`: the first object any robot geom touched, whatever the phase.
What happened to every object (lifted, carried off, pushed, knocked off the table) is read by
the clutter engine (bench.engine.clutter) after the trial.
"""

from __future__ import annotations

from dataclasses import asdict

import mujoco
import numpy as np

from bench.objects.asset import SimObject
from bench.policy import Observation
from bench.provenance import object_hash
from bench.sim.clutter import BodyHandles, ClutterScene, clutter_model, clutter_spec, object_body, place_objects
from bench.sim.observation import observe
from bench.sim.scene import SceneConfig
from bench.sim.trial.config import TrialConfig
from bench.sim.trial.env import TrialEnv


class ClutterTrialEnv(TrialEnv):
    """A TrialEnv over every object of one clutter scene's model."""

    _alone_cacheable = False  # the copy follows every object, and attempts go on from where it is

    def __init__(self, objs: list[SimObject], scene_cfg: SceneConfig, trial_cfg: TrialConfig,
                 alone_model: mujoco.MjModel | None = None) -> None:
        self.objs = list(objs)
        super().__init__(objs[0], scene_cfg, trial_cfg, alone_model)
        ng = self.model.ngeom
        self.instance_of_geom = np.full(ng, -1, np.int64)
        for i, g in enumerate(self.object_geoms):
            self.instance_of_geom[g] = i
        self._alone_copy()  # every attempt steps it: loaded now
        self._alone_geoms = [np.flatnonzero(self._alone_model.geom_bodyid == b) for b in self._alone_bodies]
        self.first_touch: int | None = None
        self.lift_heights: list[float] = []
        self.on_step = self._watch_first_touch
        self._touch_mask = np.ascontiguousarray(self.instance_of_geom >= 0, dtype=np.uint8)  # for the compiled loop

    def _world_spec(self) -> mujoco.MjSpec:
        return clutter_spec(self.objs, self.scene_cfg)

    def _model_inputs(self) -> list:
        return ["clutter-trial", [object_hash(o) for o in self.objs], [o.spec.id for o in self.objs],
                asdict(self.scene_cfg), asdict(self.cfg)]

    def _build_alone_model(self) -> mujoco.MjModel:
        return clutter_model(self.objs, self.scene_cfg)

    def _body_names(self) -> list[str]:
        return [object_body(i) for i in range(len(self.objs))]

    def _objects(self) -> list[SimObject]:
        return self.objs

    # --- the scene ---------------------------------------------------------------------
    def reset(self, scene: ClutterScene) -> None:  # type: ignore[override]
        self.model.opt.timestep = self.scene_cfg.physics.timestep
        mujoco.mj_resetData(self.model, self.data)
        self.target = self.robot.home(self.model, self.data)
        self.drive.open_fully(self.data)
        self.data.ctrl[self.grip.actuator] = 0.0
        self.data.qpos[list(self.grip.finger_qpos)] = self.cfg.gripper.max_opening / 2
        place_objects(self.model, self.data, scene, BodyHandles.of(self.model, len(self.objs)), self.object_geoms)
        mujoco.mj_resetData(self._alone_model, self._alone)
        place_objects(self._alone_model, self._alone, scene, BodyHandles.of(self._alone_model, len(self.objs)),
                      self._alone_geoms)
        self.scene = scene
        self.sim_time = 0.0
        self._max_pen = 0.0
        self._peak_contact = 0.0
        self.first_touch = None
        self.lift_heights = []
        self.z_start = [float(self.data.xipos[b][2]) for b in self.object_bodies]
        self.focus(scene.remaining())

    def observe(self, stereo=None, cached: bool = False) -> Observation:
        # `cached` is not taken up: a pile's views follow each other within one run, drawn once each
        scene = self.scene
        obs = observe(self.model, self.data, self.scene_cfg, hidden_geoms=self.grip.robot_geoms,
                      meta={"object_ids": scene.ids, "present": list(scene.present), "seed": scene.seed},
                      instance_of_geom=self.instance_of_geom)
        return self.with_geometry(self.with_stereo(obs, stereo))

    def object_positions(self) -> list[np.ndarray]:
        return [self.data.xipos[b].copy() for b in self.object_bodies]

    # --- which object the checks follow ---------------------------------------------------
    def execute(self, grasps, obs, on_phase=None, replan=None, offset=None):  # noqa: D102 (TrialEnv.execute)
        self._aim(grasps, obs)
        return super().execute(grasps, obs, on_phase=on_phase, replan=replan, offset=offset)

    def _aim(self, grasps, obs) -> None:
        """Before the trial: every present object is "the object", the nearest to the first
        reachable grasp's point the primary."""
        present = self.scene.remaining()
        chosen = self.reachable(grasps, obs, self.target) if grasps else None
        if chosen is None:
            self.focus(present)
            return
        point = chosen[2].wg.position
        nearest = min(present, key=lambda i: float(np.hypot(*(self.data.xipos[self.object_bodies[i]][:2] - point[:2]))))
        self.focus(present, nearest)

    def _phase(self, name: str, fn) -> None:
        super()._phase(name, fn)
        if name == "close":
            self._grip_focus()
        elif name == "lift":
            self.lift_heights = [float(self.data.xipos[b][2]) - z0 for b, z0 in zip(self.object_bodies, self.z_start)]

    def _grip_focus(self) -> None:
        """Narrow the checks to the objects the fingers touch (module docstring)."""
        left, right = set(), set()
        fl, fr = self.grip.finger_geoms
        for a, b in self.data.contact.geom[: self.data.ncon].tolist():
            for finger, other, side in ((a, b, None), (b, a, None)):
                inst = int(self.instance_of_geom[other])
                if inst < 0:
                    continue
                if finger == fl:
                    left.add(inst)
                elif finger == fr:
                    right.add(inst)
        both = sorted(left & right)
        held = sorted(left | right)
        if not held:
            return
        primary = both[0] if both else (min(left) if left else min(right))
        self.focus(held, primary)

    def _compiled_hook(self) -> np.ndarray | None | bool:
        """The first-touch watch in the compiled loop: it stops at the step where a robot geom
        touches an object geom, and this watch then runs on that step."""
        if self.on_step != self._watch_first_touch:
            return super()._compiled_hook()
        return None if self.first_touch is not None else self._touch_mask

    def _watch_first_touch(self, state) -> None:
        if self.first_touch is not None:
            return
        for a, b in self.data.contact.geom[: self.data.ncon].tolist():
            if self._is_robot_list[a] != self._is_robot_list[b]:
                inst = int(self.instance_of_geom[b if self._is_robot_list[a] else a])
                if inst >= 0:
                    self.first_touch = inst
                    return

