"""Robot descriptions: the simple representative system and the full RoboSimian."""
from __future__ import annotations

from skatesim.description import Robot

ROBOTS = ("simple", "robosimian")


def load_robot(name: str) -> Robot:
    """The robot description called ``name`` (ValueError naming the choices if unknown)."""
    if name == "simple":
        from skatesim.robots.simple import simple
        return simple()
    if name == "robosimian":
        from skatesim.robots.robosimian import robosimian
        return robosimian()
    raise ValueError(f"unknown robot '{name}'; choose one of {ROBOTS}")

