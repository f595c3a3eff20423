"""The paper's observation layouts (Section IV-A), with a name and unit per entry.

``ss`` and ``fs-cs`` share one layout exactly (body state, then per skate the
local x, y, z, phi and their rates, by forward kinematics), so a policy moves
between them unchanged. ``fs-js`` has the body state and the 28 joint
positions and velocities. No wheel spin is observed (no sensor on the real
wheels). Frames: body position and quaternion (w, x, y, z) in the world; both
body velocities in the world frame; skate states in the body frame.
"""
from __future__ import annotations

from dataclasses import dataclass

from skatesim.description import Robot
from skatesim.systems import System, get_system
from skatesim.systems.base import SKATES

__all__ = ["BODY", "HEIGHT_SCAN_POINTS", "SKATES", "TASK_UNITS", "ObservationLayout"]
BODY = (("base_x", "m"), ("base_y", "m"), ("base_z", "m"),
        ("base_qw", "1"), ("base_qx", "1"), ("base_qy", "1"), ("base_qz", "1"),
        ("base_vx", "m/s"), ("base_vy", "m/s"), ("base_vz", "m/s"),
        ("base_wx", "rad/s"), ("base_wy", "rad/s"), ("base_wz", "rad/s"))
# the perceptive observation's points per skate: under it, then +-radius in world x and y
HEIGHT_SCAN_POINTS = ("c", "xp", "xn", "yp", "yn")
TASK_UNITS = {"goal_x": "m", "goal_y": "m", "goal_z": "m", "neg_goal_distance": "m",
              "goal_heading_angle": "rad"}


@dataclass(frozen=True)
class ObservationLayout:
    """Names and units of the observation vector's entries, in order."""
    names: tuple[str, ...]
    units: tuple[str, ...]

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of entry ``name`` in the observation vector."""
        return self.names.index(name)

    @classmethod
    def of(cls, system: System, robot: Robot, task_names=(), height_scan: bool = False) -> "ObservationLayout":
        """The layout of a system on a robot: the body state, the system's entries, the task's
        extra entries and, if ``height_scan`` (the perceptive variant), the terrain heights
        around each skate last."""
        entries = list(BODY) + system.observation_entries(robot)
        entries += [(n, TASK_UNITS[n]) for n in task_names]
        if height_scan:
            entries += [(f"height_{s}_{p}", "m") for s in SKATES for p in HEIGHT_SCAN_POINTS]
        return cls(tuple(e[0] for e in entries), tuple(e[1] for e in entries))

    @classmethod
    def for_system(cls, system: str, robot: Robot, task_names=(), height_scan: bool = False) -> "ObservationLayout":
        """:meth:`of` the system called ``system``."""
        return cls.of(get_system(system), robot, task_names, height_scan)
