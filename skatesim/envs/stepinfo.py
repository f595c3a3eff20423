"""The types of the env core's step info: plain dicts at run time (Gymnasium wants a dict,
and rsl_rl's ``extras`` stays the dict SkateVecEnv builds), typed for readers and checkers.
Arrays are numpy arrays or torch tensors, in the core's namespace."""
from __future__ import annotations

from typing import Any, NotRequired, TypedDict

# finished episodes of one step, one row per env in ``ids``, taken before any reset
EpisodeStats = TypedDict("EpisodeStats", {
    "ids": Any,  # (k,) env ids
    "return": Any,  # (k,) episode return
    "length": Any,  # (k,) control steps
    "success": Any,  # (k,) bool
    "end_pos": Any,  # (k, 3) base position at the end
    "fell": Any,  # (k,) bool: torso contact, flip or the system's own termination
    "diverged": Any,  # (k,) bool: reset by the divergence guard
})


class StepInfo(TypedDict):
    """(N,) flags of the step for every env, and the statistics of the episodes it ended."""
    success: Any
    fell: Any
    diverged: Any
    time_out: Any
    episodes: NotRequired[EpisodeStats]
