"""Gymnasium ids, registered by entry-point string (nothing heavy is imported).

``import skatesim`` calls :func:`register_all`, the way ale_py and
gymnasium_robotics register theirs: Gymnasium 1.x loads no plugins by itself.

Each id ``skatesim/{task}-{system}-v0`` fixes a task and a system. Its registered
kwargs carry them and the id itself (``env_id``), because Gymnasium merges the
caller's kwargs over the registered ones before the env sees them: the env compares
``task`` and ``system`` with its ``env_id`` and refuses a contradiction (see
:func:`resolve_id_kwargs`), so ``gym.make("skatesim/SkateStraight-SS-v0",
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


def resolve_id_kwargs(name: str | None, task: str | None, system: str | None) -> tuple[str, str]:
    """The ``(task, system)`` an env made under id ``name`` builds: each given one must
    agree with the id (a one-line ValueError names the id, the kwarg and the id that has
    that setting), a missing one (None) comes from the id. Without an id (None) the
    defaults are skate-straight and ss."""
    given = {"task": task, "system": system}
    fixed = id_settings(name) if name is not None else {"task": "skate-straight", "system": "ss"}
    for field in ID_FIELDS:
        if name is None or given[field] is None or given[field] == fixed[field]:
            continue
        try:
            hint = f"; make {env_id(**{**fixed, field: given[field]})} instead"
        except KeyError:  # not a task or system at all: no id to point to
            hint = ""
        v.fail(name, field, given[field], f"contradicts the id, whose {field} is {fixed[field]!r}{hint}")
    return tuple(fixed[f] if given[f] is None else given[f] for f in ID_FIELDS)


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
