"""The per-step check that the object is held (the lift and the move)."""

from __future__ import annotations

from collections.abc import Callable

from bench.sim.trial.config import TrialFailure
from bench.sim.trial.state import TrialState


def holding_watch(env: TrialState, reason: str, allow_table_until_clear: bool, z0: float = 0.0) -> Callable[[float], None]:
    """A per-step check that the object is held: both fingers touch it (a contact may be
    re-detected within `contact_grace_steps`), and, once it has risen `clear_height`
    above where it lay (z0), it touches nothing but the gripper."""
    grace = env.cfg.contact_grace_steps
    missing = {"left": 0, "right": 0}
    state = {"clear": not allow_table_until_clear}

    def lose(t: float, why: str) -> None:
        env._lost = {"phase": env._phase_name, "t_s": round(t, 3), "why": why}
        raise TrialFailure(reason, f"{why} {t:.2f} s into the {env._phase_name}")

    def watch(t: float) -> None:
        left, right, table, arm = env.contacts()
        for side, touching in (("left", left), ("right", right)):
            missing[side] = 0 if touching else missing[side] + 1
            if missing[side] > grace:
                lose(t, f"the {side} finger lost the object")
        if arm:
            lose(t, "the object rests on the arm")
        if table and state["clear"]:
            lose(t, "the object touched the table again")
        if not state["clear"] and not table and env.data.xipos[env.obj_body][2] - z0 > env.cfg.clear_height:
            state["clear"] = True
    return watch
