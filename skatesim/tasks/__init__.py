"""Tasks: reward, success and task-specific observations, from plain state arrays.

Each task satisfies the :class:`~skatesim.tasks.base.Task` Protocol; :data:`TASKS` is the
one registry of them by name.
"""
from __future__ import annotations

from skatesim.tasks.base import Task, TaskName, fallen
from skatesim.tasks.skate_straight import SkateStraight
from skatesim.tasks.skate_to_goal import SkateToGoal

TASKS: dict[str, type[Task]] = {"skate-straight": SkateStraight, "skate-to-goal": SkateToGoal}

__all__ = ["TASKS", "SkateStraight", "SkateToGoal", "Task", "TaskName", "fallen", "make_task", "task_type"]


def task_type(name: str) -> type[Task]:
    """The task class called ``name`` (ValueError naming the choices if unknown)."""
    if name not in TASKS:
        raise ValueError(f"unknown task '{name}'; choose one of {tuple(TASKS)}")
    return TASKS[name]


def make_task(name: str, **kwargs) -> Task:
    """The task called ``name``, built with ``kwargs`` (ValueError naming the choices if unknown)."""
    return task_type(name)(**kwargs)
