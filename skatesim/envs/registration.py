"""Gymnasium ids, registered by entry-point string (nothing heavy is imported).

``import skatesim`` calls :func:`register_all`, the way ale_py and
gymnasium_robotics register theirs: Gymnasium 1.x loads no plugins by itself.

Each id ``skatesim/{task}-{system}-v0`` fixes a task and a system. Its registered
kwargs carry them and the id itself (``env_id``), because Gymnasium merges the
caller's kwargs over the registered ones before the env sees them: the env compares
``task`` and ``system`` with its ``env_id`` and refuses a contradiction (see
:func:`check_id_kwargs`), so ``gym.make("skatesim/SkateStraight-SS-v0",
system="fs-js")`` is an error, not an fs-js env under an ss name.
"""
from __future__ import annotations

from skatesim import validation as v

TASK_IDS = {"SkateStraight": "skate-straight", "SkateToGoal": "skate-to-goal"}
SYSTEM_IDS = {"SS": "ss", "FSCS": "fs-cs", "FSJS": "fs-js"}
# the paper's episode: 1000 control steps at 50 Hz (EnvConfig.episode_length)
MAX_EPISODE_STEPS = 1000
ENTRY_POINT = "skatesim.envs.gym_env:SkateEnv"
VECTOR_ENTRY_POINT = "skatesim.envs.gym_vector:SkateVectorEnv"
# the settings an id fixes: the kwargs that may not contradict it
ID_FIELDS = ("task", "system")


def env_id(task: str, system: str) -> str:
    """The id of a task and system (``"skate-straight", "ss"`` -> ``skatesim/SkateStraight-SS-v0``)."""
    t = {name: key for key, name in TASK_IDS.items()}[task]
    s = {name: key for key, name in SYSTEM_IDS.items()}[system]
    return f"skatesim/{t}-{s}-v0"


def env_ids() -> list[str]:
    """Every registered id, ``skatesim/{task}-{system}-v0``."""
    return [env_id(task, system) for task in TASK_IDS.values() for system in SYSTEM_IDS.values()]


def id_settings(name: str) -> dict[str, str]:
    """The task and system an id fixes, as ``{"task": ..., "system": ...}``; ValueError
    for a name that is not one of :func:`env_ids`."""
    for task in TASK_IDS.values():
        for system in SYSTEM_IDS.values():
            if env_id(task, system) == name:
                return {"task": task, "system": system}
    v.fail("skatesim env", "env_id", name, f"is not a skatesim id; choose one of {env_ids()}")


def check_id_kwargs(name: str | None, task: str, system: str) -> None:
    """Refuse a ``task`` or ``system`` that contradicts the id ``name`` (None: made
    without an id, nothing to compare) with a one-line ValueError naming the id, the
    kwarg and the id that does have that setting."""
    if name is None:
        return
    fixed = id_settings(name)
    given = {"task": task, "system": system}
    for field in ID_FIELDS:
        if given[field] != fixed[field]:
            wanted = {**fixed, field: given[field]}
            try:
                hint = f"; make {env_id(**wanted)} instead"
            except KeyError:  # not a task or system at all: EnvConfig would name the choices
                hint = ""
            v.fail(name, field, given[field], f"contradicts the id, whose {field} is {fixed[field]!r}{hint}")


def register_all() -> None:
    """Register every id with Gymnasium (idempotent)."""
    import gymnasium as gym

    for task in TASK_IDS.values():
        for system in SYSTEM_IDS.values():
            name = env_id(task, system)
            if name in gym.registry:
                continue
            gym.register(name, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                         kwargs={"task": task, "system": system, "env_id": name},
                         max_episode_steps=MAX_EPISODE_STEPS, disable_env_checker=False)
