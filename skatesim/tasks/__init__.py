"""Tasks: reward, success and task-specific observations, from plain state arrays."""
from __future__ import annotations

from skatesim.tasks.skate_straight import SkateStraight
from skatesim.tasks.skate_to_goal import SkateToGoal

def fallen(torso_contact, base_quat):
    """The torso touched the ground or the body turned over (every system ends an episode so)."""
    from skatesim.rotations import up_z

    return torso_contact | (up_z(base_quat) < 0.0)


TASKS = {"skate-straight": SkateStraight, "skate-to-goal": SkateToGoal}


def make_task(name: str, **kwargs):
    """The task called ``name``, built with ``kwargs`` (ValueError naming the choices if unknown)."""
    if name not in TASKS:
        raise ValueError(f"unknown task '{name}'; choose one of {tuple(TASKS)}")
    return TASKS[name](**kwargs)
