"""The per-step checks of a trial's motions: the approach's guard, and the check that the
object is held (the lift and the move). Each is a callable `watch(t)` run after every step,
and tells the compiled loop (bench.sim.trial.compiled) how to run it without Python
(`to_loop`) and what its steps changed (`from_loop`)."""

from __future__ import annotations

from bench.sim.trial import compiled
from bench.sim.trial.config import TrialFailure
from bench.sim.trial.state import TrialState


class ApproachGuard:
    """The guarded approach: the trial ends in a collision when the robot runs into the
    object deeper than approach_interference, or pushes on anything harder than
    approach_force_limit (a protective stop)."""

    def __init__(self, env: TrialState) -> None:
        self.env = env

    def __call__(self, t: float) -> None:
        env, cfg = self.env, self.env.cfg
        depth, geom = env.robot_object_depth()
        if depth > cfg.approach_interference:
            raise TrialFailure("collision", f"the {env._geom_name(geom)} ran into the object ({depth * 1000:.1f} mm deep) "
                                        f"{t:.2f} s into the approach")
        force, geom = env.robot_contact_force()
        if force > cfg.approach_force_limit:
            raise TrialFailure("collision", f"protective stop: {force:.0f} N on the {env._geom_name(geom)} "
                                        f"{t:.2f} s into the approach")

    def to_loop(self, s: compiled.StepLoop) -> None:
        s.watch = compiled.WATCH_GUARD
        s.interference, s.force_limit = self.env.cfg.approach_interference, self.env.cfg.approach_force_limit

    def from_loop(self, s: compiled.StepLoop) -> None:
        pass  # no state


class HoldingWatch:
    """The object is held: both fingers touch it (a contact may be re-detected within
    `contact_grace_steps`), and, once it has risen `clear_height` above where it lay (z0),
    it touches nothing but the gripper."""

    def __init__(self, env: TrialState, reason: str, allow_table_until_clear: bool, z0: float = 0.0) -> None:
        self.env, self.reason, self.z0 = env, reason, z0
        self.grace = env.cfg.contact_grace_steps
        self.missing_left = self.missing_right = 0  # steps in a row without that finger's contact
        self.clear = not allow_table_until_clear

    def _lose(self, t: float, why: str) -> None:
        env = self.env
        env._lost = {"phase": env._phase_name, "t_s": round(t, 3), "why": why}
        raise TrialFailure(self.reason, f"{why} {t:.2f} s into the {env._phase_name}")

    def __call__(self, t: float) -> None:
        env = self.env
        left, right, table, arm = env.contacts()
        self.missing_left = 0 if left else self.missing_left + 1
        if self.missing_left > self.grace:
            self._lose(t, "the left finger lost the object")
        self.missing_right = 0 if right else self.missing_right + 1
        if self.missing_right > self.grace:
            self._lose(t, "the right finger lost the object")
        if arm:
            self._lose(t, "the object rests on the arm")
        if table and self.clear:
            self._lose(t, "the object touched the table again")
        if not self.clear and not table and env.data.xipos[env.obj_body][2] - self.z0 > env.cfg.clear_height:
            self.clear = True

    def to_loop(self, s: compiled.StepLoop) -> None:
        s.watch = compiled.WATCH_HOLDING
        s.grace, s.missing_l, s.missing_r, s.clear = self.grace, self.missing_left, self.missing_right, int(self.clear)
        s.obj_body, s.z0, s.clear_height = self.env.obj_body, self.z0, self.env.cfg.clear_height

    def from_loop(self, s: compiled.StepLoop) -> None:
        self.missing_left, self.missing_right, self.clear = s.missing_l, s.missing_r, bool(s.clear)

