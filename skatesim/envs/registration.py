"""Gymnasium ids, registered by entry-point string (nothing heavy is imported).

``import skatesim`` calls :func:`register_all`, the way ale_py and
gymnasium_robotics register theirs: Gymnasium 1.x loads no plugins by itself.
"""
from __future__ import annotations

TASK_IDS = {"SkateStraight": "skate-straight", "SkateToGoal": "skate-to-goal"}
SYSTEM_IDS = {"SS": "ss", "FSCS": "fs-cs", "FSJS": "fs-js"}
# the paper's episode: 1000 control steps at 50 Hz (EnvConfig.episode_length)
MAX_EPISODE_STEPS = 1000
ENTRY_POINT = "skatesim.envs.gym_env:SkateEnv"
VECTOR_ENTRY_POINT = "skatesim.envs.gym_vector:SkateVectorEnv"


def env_ids() -> list[str]:
    """Every registered id, ``skatesim/{task}-{system}-v0``."""
    return [f"skatesim/{t}-{s}-v0" for t in TASK_IDS for s in SYSTEM_IDS]


def register_all() -> None:
    """Register every id with Gymnasium (idempotent)."""
    import gymnasium as gym

    for t, task in TASK_IDS.items():
        for s, system in SYSTEM_IDS.items():
            env_id = f"skatesim/{t}-{s}-v0"
            if env_id in gym.registry:
                continue
            gym.register(env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                         kwargs={"task": task, "system": system}, max_episode_steps=MAX_EPISODE_STEPS,
                         disable_env_checker=False)
