"""Robot descriptions: the simple representative system and the full RoboSimian."""
from __future__ import annotations

from skatesim.description import Robot

ROBOTS = ("simple", "robosimian")


def load_robot(name: str) -> Robot:
    if name == "simple":
        from skatesim.robots.simple import simple
        return simple()
    if name == "robosimian":
        from skatesim.robots.robosimian import robosimian
        return robosimian()
    raise ValueError(f"unknown robot '{name}'; choose one of {ROBOTS}")


def robot_for_system(system: str) -> Robot:
    """The paper's systems: ss -> simple; fs-cs and fs-js -> robosimian."""
    if system == "ss":
        return load_robot("simple")
    if system in ("fs-cs", "fs-js"):
        return load_robot("robosimian")
    raise ValueError(f"unknown system '{system}'; choose one of ('ss', 'fs-cs', 'fs-js')")
