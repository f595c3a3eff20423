"""The simple system: a torso on four floating skate bases (slides x, y, z and a yaw hinge)."""
from __future__ import annotations

import numpy as np

from skatesim.action_spaces import SkateActions
from skatesim.systems.base import System, skate_box


class SimpleSystem(System):
    """ss: the skate references are the slide and yaw servo targets themselves."""

    name = "ss"
    robot = "simple"

    def action_space(self, robot, cfg, num_envs, xp, nominal):
        """Skate references on the lattice, no IK."""
        return SkateActions(robot, num_envs, skate_box(cfg), xp=xp)

    def skate_targets(self, robot, offsets: np.ndarray, ik=None) -> np.ndarray:
        """The simple system's actuators are (x, y, z, phi) per skate, in skate order."""
        return offsets.reshape(len(offsets), -1)


class DerivedSimpleSystem(SimpleSystem):
    """ss on the slide model derived from the full robot's limbs (robots/derive.py): the
    same spaces as ss, so its policies run on ss and fs-cs alike."""

    name = "ss-derived"
    robot = "simple-derived"
