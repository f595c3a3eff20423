"""What a task owns, behind one Protocol: its reward, its success, its task observation.

Adding a task is one module with a class that satisfies :class:`Task` and one line in
``skatesim/tasks/__init__.py``'s ``TASKS``.
"""
from __future__ import annotations

from typing import ClassVar, Literal, Protocol, runtime_checkable

from skatesim.rotations import up_z

TaskName = Literal["skate-straight", "skate-to-goal"]


class TaskSettings(Protocol):
    """The settings a task is built from (EnvConfig has them)."""
    goal: tuple[float, float]
    success_radius: float
    success_bonus: float


@runtime_checkable
class Task(Protocol):
    """A task: arrays in are numpy arrays or torch tensors, results of the same kind."""
    name: ClassVar[str]
    obs_names: ClassVar[tuple[str, ...]]  # the task's observation entries, after the system's
    has_success: ClassVar[bool]  # whether episodes can end in success (else success() is all False)
    # the paper's env settings for this task (EnvConfig.for_task), beyond the defaults
    paper_env: ClassVar[dict]

    @classmethod
    def from_settings(cls, cfg: TaskSettings, control_dt: float, standing_height: float) -> "Task":
        """The task as a config asks for it, for a robot standing ``standing_height`` (m) high."""

    def reset(self, env_ids, base_pos) -> None:
        """Start new episodes in ``env_ids``."""

    def reward(self, prev_pos, pos):
        """(N,) reward of the control step from base positions ``prev_pos`` to ``pos``."""

    def observe(self, base_pos, base_quat):
        """(N, len(obs_names)) task observation."""

    def success(self, base_pos):
        """(N,) bool: the episode succeeded."""


def fallen(torso_contact, base_quat):
    """The torso touched the ground or the body turned over (every system ends an episode so)."""
    return torso_contact | (up_z(base_quat) < 0.0)
