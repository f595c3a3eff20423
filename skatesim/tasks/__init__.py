"""Tasks: reward, success and task-specific observations, from plain state arrays."""
from __future__ import annotations

from skatesim.tasks.skate_straight import SkateStraight
from skatesim.tasks.skate_to_goal import SkateToGoal

TASKS = {"skate-straight": SkateStraight, "skate-to-goal": SkateToGoal}


def make_task(name: str, **kwargs):
    if name not in TASKS:
        raise ValueError(f"unknown task '{name}'; choose one of {tuple(TASKS)}")
    return TASKS[name](**kwargs)
