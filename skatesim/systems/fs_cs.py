"""The full robot trained in Cartesian (skate) space: skate references through IK to the joints."""
from __future__ import annotations

import numpy as np

from skatesim.action_spaces import SkateActions
from skatesim.ik import make_ik, nominal_skate_states
from skatesim.systems.base import System, skate_box


class CartesianSystem(System):
    """fs-cs: the ss action space and observation on RoboSimian, joints by IK (``ik_mode``)."""

    name = "fs-cs"
    robot = "robosimian"
    needs_ik = True

    def action_space(self, robot, cfg, num_envs, xp, nominal):
        """Skate references on the lattice, solved to 28 joint targets by the IK mode."""
        box = skate_box(cfg)
        ik = make_ik(robot, cfg.ik_mode, box=box)
        return SkateActions(robot, num_envs, box, ik=ik, nominal=nominal, xp=xp)

    def skate_targets(self, robot, offsets: np.ndarray, ik=None) -> np.ndarray:
        """Nominal skate states plus ``offsets``, solved by ``ik``."""
        return ik.solve(nominal_skate_states(robot)[None] + offsets)
