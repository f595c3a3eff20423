"""The skatesim metadata a checkpoint carries, ``ckpt["infos"]["skatesim"]``, as one typed value.

On disk it stays the plain dict every earlier skatesim wrote (``torch.load(weights_only=True)``
reads only plain data), so :meth:`CheckpointMeta.to_dict` writes that layout and
:meth:`CheckpointMeta.from_dict` reads it, old files included: a key added later is filled as the
code before it assumed (no ``averaged_iterations``: the checkpoint is one training state, not a mean).
"""
from __future__ import annotations

from dataclasses import dataclass

from skatesim import validation as v
from skatesim.systems.base import SystemName
from skatesim.tasks.base import TaskName

# the keys every skatesim checkpoint has held since metadata was written (older ones are refused)
WHERE = "checkpoint's skatesim metadata"  # how its messages name it
REQUIRED = ("system", "task", "num_obs", "num_actions", "iteration", "env_steps", "wall_clock_s", "config")


class MetaError(ValueError):
    """Checkpoint metadata that is missing or malformed (the checkpoint readers raise it as a CheckpointError)."""


@dataclass(frozen=True)
class CheckpointMeta:
    """What a checkpoint was made by: the system and task, the networks' input and output sizes,
    the training counters at the save, and the run's config; ``averaged_iterations`` names the
    checkpoints a weight average was taken over (``train/ppo/averaging.py``), None for a training state."""

    system: SystemName
    task: TaskName
    num_obs: int
    num_actions: int
    iteration: int  # 0-based, of the update just saved
    env_steps: int
    wall_clock_s: float
    config: dict  # the run's TrainConfig.to_dict() as saved (TrainConfig.from_dict rebuilds it)
    averaged_iterations: tuple[int, ...] | None = None

    def to_dict(self) -> dict:
        """The checkpoint's plain layout, keys in the order skatesim has always written them."""
        d = {"system": self.system, "task": self.task, "num_obs": self.num_obs, "num_actions": self.num_actions,
             "iteration": self.iteration, "env_steps": self.env_steps, "wall_clock_s": self.wall_clock_s,
             "config": self.config}
        if self.averaged_iterations is not None:
            d["averaged_iterations"] = list(self.averaged_iterations)
        return d

    @classmethod
    def from_dict(cls, d) -> "CheckpointMeta":
        """The metadata of a checkpoint's ``infos["skatesim"]``; unknown keys are ignored, a missing
        or ill-typed one is a :class:`MetaError` naming it."""
        if not isinstance(d, dict):
            raise MetaError("checkpoint has no skatesim metadata (not written by skatesim train)")
        missing = [k for k in REQUIRED if k not in d]
        if missing:
            raise MetaError(f"checkpoint's skatesim metadata lacks {missing}")
        for key in ("system", "task"):
            if not isinstance(d[key], str):
                raise MetaError(f"checkpoint's skatesim metadata has {key} = {d[key]!r}, not a name")
        if not isinstance(d["config"], dict):
            raise MetaError(f"checkpoint's skatesim metadata has a {type(d['config']).__name__} config, not a dict")
        averaged = d.get("averaged_iterations")
        if averaged is not None and (not isinstance(averaged, (list, tuple))
                                     or any(isinstance(i, bool) or not isinstance(i, int) for i in averaged)):
            raise MetaError(f"checkpoint's skatesim metadata has averaged_iterations = {averaged!r}, "
                            "not a list of iterations")
        return cls(system=d["system"], task=d["task"], num_obs=_integer(d, "num_obs"),
                   num_actions=_integer(d, "num_actions"), iteration=_integer(d, "iteration"),
                   env_steps=_integer(d, "env_steps"), wall_clock_s=_number(d, "wall_clock_s"), config=d["config"],
                   averaged_iterations=None if averaged is None else tuple(averaged))


def _integer(d: dict, key: str) -> int:
    return v.integer(WHERE, key, d[key], error=MetaError, kind="key")


def _number(d: dict, key: str) -> float:
    return v.number(WHERE, key, d[key], error=MetaError, kind="key")
