"""Gymnasium ids, registered by entry-point string (nothing heavy is imported)."""
from __future__ import annotations

TASK_IDS = {"SkateStraight": "skate-straight", "SkateToGoal": "skate-to-goal"}
SYSTEM_IDS = {"SS": "ss", "FSCS": "fs-cs", "FSJS": "fs-js"}


def env_ids() -> list[str]:
    return [f"skatesim/{t}-{s}-v0" for t in TASK_IDS for s in SYSTEM_IDS]


def register_all() -> None:
    import gymnasium as gym

    for t, task in TASK_IDS.items():
        for s, system in SYSTEM_IDS.items():
            env_id = f"skatesim/{t}-{s}-v0"
            if env_id in gym.registry:
                continue
            gym.register(env_id, entry_point="skatesim.envs.gym_env:SkateEnv",
                         kwargs={"task": task, "system": system}, max_episode_steps=None,
                         disable_env_checker=False)
