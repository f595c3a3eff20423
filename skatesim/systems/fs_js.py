"""The full robot trained in joint space: 28 joint references, joint states observed."""
from __future__ import annotations

from skatesim.action_spaces import JointActions
from skatesim.systems.base import System


class JointSystem(System):
    """fs-js: joint references moved by eps; ends on self contact or non-skate ground contact."""

    name = "fs-js"
    robot = "robosimian"
    skate_space = False

    def action_space(self, robot, cfg, num_envs, xp, nominal):
        """The actuated joints' references, within their limits."""
        return JointActions(robot, num_envs, eps=cfg.eps_joint, xp=xp)

    def observation_entries(self, robot):
        """Actuated joint positions, then their velocities, in description order."""
        unit = {"hinge": ("rad", "rad/s"), "slide": ("m", "m/s")}
        kinds = {j.name: j.kind for j in robot.joints}
        names = robot.actuated_joint_names
        return ([(f"q_{n}", unit[kinds[n]][0]) for n in names]
                + [(f"qd_{n}", unit[kinds[n]][1]) for n in names])

    def observe(self, core, state):
        """Actuated joint positions and velocities; no skate states."""
        act = core.xp.const(core.sim.actuated_index)
        return [state.joint_pos[:, act], state.joint_vel[:, act]], None

    def terminated(self, state):
        """Any self contact or ground contact of a body other than the skate wheels."""
        return state.self_contact | state.nonskate_contact
