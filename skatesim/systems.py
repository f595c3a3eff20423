"""The paper's three systems and how each names its robot and action layer."""
from __future__ import annotations

SYSTEMS = ("ss", "fs-cs", "fs-js")
ROBOT_OF_SYSTEM = {"ss": "simple", "fs-cs": "robosimian", "fs-js": "robosimian"}
# How fs-cs turns skate offsets into joint targets (skatesim.ik): live solve, lattice table, memo cache.
IK_MODES = ("function", "table", "cache")
# The skate-to-goal task's goal (m, world frame); the robot starts at the origin.
DEFAULT_GOAL = (5.0, 0.0)


def check_system(system: str) -> str:
    """``system`` if it is one of SYSTEMS; ValueError naming the choices otherwise."""
    if system not in SYSTEMS:
        raise ValueError(f"unknown system '{system}'; choose one of {SYSTEMS}")
    return system
