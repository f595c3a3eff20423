"""What a system (the paper's ss, fs-cs, fs-js) owns: its robot, its action space, the
system part of its observation, its extra termination and whether it needs IK.

The env core asks the system instead of comparing its name; adding a system is one
module with a :class:`System` subclass and one line in ``skatesim/systems/__init__.py``.
"""
from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from skatesim.action_spaces import JointActions, SkateActions
from skatesim.description import Robot
from skatesim.ik import MODES, SkateBox

SystemName = Literal["ss", "fs-cs", "fs-js", "ss-derived"]
IKMode = Literal["function", "table", "cache"]
# How fs-cs turns skate offsets into joint targets (skatesim.ik): live solve, lattice table, memo cache.
IK_MODES: tuple[str, ...] = MODES
# Where a skate reference's step is slowed to the joints' speed (systems with IK only):
# 'joint': each joint target on its own, by the backends' slew (the paper's set-up);
# 'task': the skate references before the IK, in the direction asked (skatesim/ik/slew.py).
ReferenceSlew = Literal["joint", "task"]
REFERENCE_SLEWS: tuple[str, ...] = ("joint", "task")
# The skate-to-goal task's goal (m, world frame); the robot starts at the origin.
DEFAULT_GOAL = (5.0, 0.0)
SKATES = ("fr", "rr", "rl", "fl")


class ActionSettings(Protocol):
    """The settings an action space is built from (EnvConfig has them)."""
    eps_y: float
    eps_phi: float
    eps_joint: float
    box_y: float
    box_phi: float
    ik_mode: str
    reference_slew: str
    dt: float
    decimation: int


def skate_box(cfg: ActionSettings) -> SkateBox:
    """The skate-reference lattice: only y and phi move, within +-box_y and +-box_phi."""
    return SkateBox((0.0, -cfg.box_y, 0.0, -cfg.box_phi), (0.0, cfg.box_y, 0.0, cfg.box_phi),
                    (0.01, cfg.eps_y, 0.01, cfg.eps_phi))


def skate_entries() -> list[tuple[str, str]]:
    """Per skate the local x, y, z, phi, then per skate their rates (name, unit)."""
    out = []
    for s in SKATES:
        out += [(f"skate_{s}_x", "m"), (f"skate_{s}_y", "m"), (f"skate_{s}_z", "m"), (f"skate_{s}_phi", "rad")]
    for s in SKATES:
        out += [(f"skate_{s}_vx", "m/s"), (f"skate_{s}_vy", "m/s"), (f"skate_{s}_vz", "m/s"),
                (f"skate_{s}_dphi", "rad/s")]
    return out


class System:
    """One of the paper's systems. Subclasses set the class attributes and implement
    :meth:`action_space`; the defaults are a skate-space system without IK."""

    name: SystemName
    robot: str  # the robot description it runs (skatesim.robots.load_robot)
    needs_ik: bool = False  # skate references reach the joints through inverse kinematics
    # actions move skate references (ss, fs-cs: the open-loop gait and the reference analyses
    # apply); False: joint references (fs-js)
    skate_space: bool = True

    def action_space(self, robot: Robot, cfg: ActionSettings, num_envs: int, xp,
                     nominal: np.ndarray) -> SkateActions | JointActions:
        """The system's action space for ``num_envs`` envs on namespace ``xp``."""
        raise NotImplementedError

    def observation_entries(self, robot: Robot) -> list[tuple[str, str]]:
        """(name, unit) of the system's part of the observation, after the body state."""
        return skate_entries()

    def observe(self, core, state) -> tuple[list, object]:
        """The system's observation arrays from ``state`` and the body-frame skate states
        they used (None where none were needed). ``core`` is the env core (its kinematics)."""
        skates, rates = core.skate_states(state)
        n = core.num_envs
        return [skates.reshape(n, -1), rates.reshape(n, -1)], skates

    def terminated(self, state):
        """(N,) bool: episodes the system ends beyond every system's fall; None: no extra rule."""
        return None

    def skate_targets(self, robot: Robot, offsets: np.ndarray, ik=None) -> np.ndarray:
        """Servo targets for skate offsets (N, 4, 4) from the nominal pose (the open-loop gait)."""
        raise ValueError(f"system '{self.name}' is not driven in skate space: use system 'ss' or 'fs-cs'")
