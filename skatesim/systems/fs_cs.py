"""The full robot trained in Cartesian (skate) space: skate references through IK to the joints."""
from __future__ import annotations

import numpy as np

from skatesim.action_spaces import SkateActions
from skatesim.ik import make_ik, nominal_skate_states
from skatesim.ik.slew import TaskSpaceSlew
from skatesim.systems.base import System, skate_box


class CartesianSystem(System):
    """fs-cs: the ss action space and observation on RoboSimian, joints by IK (``ik_mode``)."""

    name = "fs-cs"
    robot = "robosimian"
    needs_ik = True

    def action_space(self, robot, cfg, num_envs, xp, nominal):
        """Skate references on the lattice, solved to 28 joint targets by the IK mode; with
        ``reference_slew`` 'task' slewed in task space first (:class:`TaskSpaceSlew`, its own
        live IK: slewed references leave the lattice) at the slowest joint's speed rating."""
        box = skate_box(cfg)
        ik = make_ik(robot, cfg.ik_mode, box=box)
        slew = None
        if cfg.reference_slew == "task":
            vmax = min(a.velocity_limit for a in robot.actuators)
            slew = TaskSpaceSlew(make_ik(robot, "function", box=box), cfg.dt * cfg.decimation, vmax, num_envs, xp)
        return SkateActions(robot, num_envs, box, ik=ik, nominal=nominal, xp=xp, slew=slew)

    def skate_targets(self, robot, offsets: np.ndarray, ik=None) -> np.ndarray:
        """Nominal skate states plus ``offsets``, solved by ``ik``."""
        return ik.solve(nominal_skate_states(robot)[None] + offsets)
