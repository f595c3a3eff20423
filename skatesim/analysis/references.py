"""Sequences of skate references to replay on any system: the gait, chirps, steps, a policy's.

A reference sequence is what a policy (or the gait) asks of the skates: per control step
and skate, the offsets (dx, dy, dz, dphi) from the nominal skate state, in the body frame,
exactly what ``SkateActions.offsets`` holds. Skate order is the robots' (fr, rr, rl, fl).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

from skatesim import validation as v
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.gait import OpenLoopGait
from skatesim.ik.slew import TaskSpaceSlew

Axis = Literal["x", "y", "z", "phi"]
AXES: tuple[Axis, ...] = ("x", "y", "z", "phi")
SKATE_NAMES = ("fr", "rr", "rl", "fl")


@dataclass(frozen=True)
class References:
    """Skate offsets (T, 4, 4) from the nominal pose, one row per control step of ``control_dt``."""
    name: str
    control_dt: float
    offsets: np.ndarray

    def __post_init__(self):
        where = f"References '{self.name}'"
        v.number(where, "control_dt", self.control_dt, minimum=0, open_min=True)
        a = np.asarray(self.offsets, dtype=float)
        if a.ndim != 3 or a.shape[1:] != (4, 4) or len(a) < 2:
            v.fail(where, "offsets", f"shape {a.shape}", "must have shape (T >= 2, 4, 4)")
        if not np.all(np.isfinite(a)):
            v.fail(where, "offsets", "non-finite values", "must be finite")
        object.__setattr__(self, "offsets", a)

    @property
    def steps(self) -> int:
        """Number of control steps."""
        return len(self.offsets)

    @property
    def times(self) -> np.ndarray:
        """Time at the end of each control step (s)."""
        return self.control_dt * np.arange(1, self.steps + 1)


def _steps_of(seconds: float, control_dt: float, where: str) -> int:
    v.number(where, "seconds", seconds, minimum=0, open_min=True)
    v.number(where, "control_dt", control_dt, minimum=0, open_min=True)
    return max(2, int(round(seconds / control_dt)))


def gait_references(seconds: float = 10.0, control_dt: float = 0.02, gait: OpenLoopGait | None = None) -> References:
    """The open-loop gait (``skatesim.gait``) sampled at the end of each control step, as
    ``run_openloop`` feeds it."""
    n = _steps_of(seconds, control_dt, "gait_references")
    gait = gait or OpenLoopGait()
    return References("gait", control_dt, np.stack([gait.offsets(control_dt * (k + 1)) for k in range(n)]))


def _axis_index(axis: str, where: str) -> int:
    return AXES.index(v.choice(where, "axis", axis, AXES))


def _skate_mask(skates, where: str) -> np.ndarray:
    skates = SKATE_NAMES if skates is None else tuple(skates)
    for s in skates:
        v.choice(where, "skates", s, SKATE_NAMES)
    return np.array([s in skates for s in SKATE_NAMES])


def chirp_references(axis: Axis, amplitude: float, f0_hz: float = 0.2, f1_hz: float = 4.0,
                     seconds: float = 10.0, control_dt: float = 0.02, skates=None) -> References:
    """A linear chirp a sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T))) on one axis of ``skates``
    (default all four, in phase), the others at nominal: bandwidth and saturation by frequency."""
    where = "chirp_references"
    k = _axis_index(axis, where)
    v.number(where, "amplitude", amplitude, minimum=0, open_min=True)
    v.number(where, "f0_hz", f0_hz, minimum=0)
    v.number(where, "f1_hz", f1_hz, minimum=0)
    n = _steps_of(seconds, control_dt, where)
    t = control_dt * np.arange(1, n + 1)
    T = n * control_dt
    out = np.zeros((n, 4, 4))
    out[:, _skate_mask(skates, where), k] = (amplitude * np.sin(
        2 * math.pi * (f0_hz * t + (f1_hz - f0_hz) * t * t / (2 * T))))[:, None]
    return References(f"chirp-{axis}", control_dt, out)


def step_references(axis: Axis, size: float, seconds: float = 2.0, control_dt: float = 0.02,
                    start_s: float = 0.2, skates=None) -> References:
    """A step of ``size`` on one axis of ``skates`` at ``start_s``, held to the end."""
    where = "step_references"
    k = _axis_index(axis, where)
    v.number(where, "size", size)
    n = _steps_of(seconds, control_dt, where)
    t = control_dt * np.arange(1, n + 1)
    out = np.zeros((n, 4, 4))
    out[np.ix_(t > start_s + 1e-12, _skate_mask(skates, where), [k])] = size
    return References(f"step-{axis}", control_dt, out)


def quantised(refs: References, eps: float | tuple = 0.01) -> References:
    """``refs`` rounded to the action lattice (multiples of eps per axis): what an IK table
    keyed on that lattice can be asked."""
    e = np.broadcast_to(np.asarray(eps, dtype=float), (4,))
    if not np.all(e > 0):
        v.fail("quantised", "eps", eps, "must be positive")
    return References(f"{refs.name}-quantised", refs.control_dt, np.round(refs.offsets / e) * e)


def upsampled(refs: References, factor: int) -> References:
    """``refs`` at ``factor`` times the rate, moving linearly from each control step's
    references to the next: the task-space slew an IK solved at every physics step sees
    (replay with ``control_dt = refs.control_dt / factor``)."""
    factor = v.integer("upsampled", "factor", factor, minimum=1)
    a = np.concatenate([np.zeros((1, 4, 4)), refs.offsets])
    w = (np.arange(1, factor + 1) / factor)[None, :, None, None]
    fine = a[:-1, None] + w * (a[1:] - a[:-1])[:, None]
    return References(f"{refs.name}-x{factor}", refs.control_dt / factor, fine.reshape(-1, 4, 4))


def joint_rate_slewed(refs: References, ik, vmax: float = 1.0) -> References:
    """``refs`` through the env core's task-space slew (:class:`TaskSpaceSlew`, one env, from
    the nominal pose) on ``ik``, a skate IK mode of a hinge-limbed robot that solves off the lattice."""
    slew = TaskSpaceSlew(ik, refs.control_dt, vmax)
    return References(f"{refs.name}-joint-slewed", refs.control_dt,
                      np.stack([slew(w[None])[0] for w in refs.offsets]))


def policy_references(act: Callable[[np.ndarray], np.ndarray], cfg: EnvConfig, steps: int = 1000,
                      name: str = "policy") -> References:
    """The skate references a policy asks for over one episode on ``cfg``'s system (one
    env, ``cfg.seed``): ``act`` maps observations (1, num_obs) to actions (1, num_actions)
    (a loaded policy's ``act``). Pass ``cfg`` with zero ``init_*_noise`` for the replays'
    start (the nominal standing pose at rest)."""
    v.integer("policy_references", "steps", steps, minimum=2)
    if not cfg.system_spec.skate_space:
        v.fail("policy_references", "system", cfg.system, "has joint references, not skate references")
    env = SkateBatchEnv(cfg.replace(num_envs=1), auto_reset=False)
    try:
        obs = env.reset()
        out = []
        for _ in range(steps):
            obs, _, term, trunc, _ = env.step(act(obs))
            out.append(np.array(env.actions.offsets[0], dtype=float))
            if bool(term[0]) or bool(trunc[0]):
                break
    finally:
        env.close()
    return References(name, env.control_dt, np.stack(out))
