"""The one way to open an object for trials: `ObjectSim.open(spec, scene_cfg, trial_cfg)`.

Opening builds the object (validated, normalised, decomposed: bench.objects) and compiles its
robot-free scene model once; when that model was compiled before (it is in the model cache),
it is read only when something needs it: settling a scene that is not cached, or stepping the
robot-free copy whose pose is not cached (bench.sim.alone_cache). A run on cached scenes never
reads it. Then, for any number of seeds and gripper settings:
- `scene(seed)`: the settled scene, from the settled-scene cache (bench.sim.scene_cache);
- `env(jaw=None, trial=None)`: a TrialEnv per trial setting (each jaw size is one), compiled
  on first use and kept; every one shares the robot-free model, which judges collisions;
- `observe(seed)`: the scene and what the fixed camera shows of it with the robot parked.

`bench run`, `bench dataset`, `bench eval-rect`, `bench trial`, `bench scene` and the
measurement scripts all open objects here, so each gets the caches and a single compile of
the scene model.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco

from bench.objects.asset import SimObject, build_object
from bench.objects.sets import ObjectSpec
from bench.policy import Observation
from bench.provenance import object_hash
from bench.sim.model_cache import is_cached
from bench.sim.observation import observe, place_object
from bench.sim.scene import Scene, SceneConfig, scene_model, scene_model_inputs, scene_spec
from bench.sim.scene_cache import scene_key, settled_scene
from bench.sim.trial import TrialConfig, TrialEnv


@dataclass
class ObjectSim:
    obj: SimObject
    scene_cfg: SceneConfig
    trial_cfg: TrialConfig
    scene_key: str  # bench.sim.scene_cache.scene_key: the key its settled scenes share
    asset_hash: str  # bench.provenance.object_hash: what the object was, as simulated
    _scene_model: mujoco.MjModel | None = None  # when read or compiled
    _envs: dict[TrialConfig, TrialEnv] = field(default_factory=dict)

    @classmethod
    def open(cls, spec: ObjectSpec, scene_cfg: SceneConfig | None = None,
             trial_cfg: TrialConfig | None = None) -> ObjectSim:
        """Build and compile one object; a BenchError (MeshError) when it cannot be simulated."""
        scene_cfg = scene_cfg or SceneConfig()
        obj = build_object(spec)
        sim = cls(obj, scene_cfg, trial_cfg or TrialConfig(), scene_key(obj, scene_cfg), object_hash(obj))
        if not is_cached(scene_model_inputs(obj, scene_cfg)):
            sim.scene_model  # compiled here: a model that does not compile is this object's error
        return sim

    @property
    def scene_model(self) -> mujoco.MjModel:
        """The robot-free scene model (table, camera, object), read or compiled on first use."""
        if self._scene_model is None:
            self._scene_model = scene_model(self.obj, self.scene_cfg)
        return self._scene_model

    @property
    def scene_spec(self) -> mujoco.MjSpec:
        """The robot-free scene's spec, for `bench scene`'s XML: built when asked for, not kept
        (it holds a copy of the meshes)."""
        return scene_spec(self.obj, self.scene_cfg)

    def scene(self, seed: int) -> Scene:
        """The scene of `seed`, settled (UnsettledScene when the object never comes to rest)."""
        return settled_scene(self.obj, seed, self.scene_cfg, lambda: self.scene_model, self.scene_key)

    def env(self, jaw: float | None = None, trial: TrialConfig | None = None) -> TrialEnv:
        """The TrialEnv of `trial` (default: the one opened with) with the finger width `jaw`
        (metres; default: the config's), compiled once and kept."""
        cfg = trial or self.trial_cfg
        if jaw is not None and jaw != cfg.gripper.jaw:
            cfg = replace(cfg, gripper=replace(cfg.gripper, jaw=jaw))
        if cfg not in self._envs:
            self._envs[cfg] = TrialEnv(self.obj, self.scene_cfg, cfg, alone_model=lambda: self.scene_model)
        return self._envs[cfg]

    def observe(self, seed: int, jaw: float | None = None) -> tuple[Scene, Observation]:
        """The settled scene of `seed` and the fixed camera's view of it, the robot parked,
        as a trial starts (the env is left reset to that scene)."""
        scene = self.scene(seed)
        env = self.env(jaw)
        env.reset(scene)
        return scene, env.observe()

    def observe_without_robot(self, scene: Scene) -> Observation:
        """The fixed camera's view of `scene` in the robot-free model (`bench scene`)."""
        data = mujoco.MjData(self.scene_model)
        place_object(self.scene_model, data, scene)
        return observe(self.scene_model, data, self.scene_cfg)
