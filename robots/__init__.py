"""Robot descriptions: the simple representative system and the full RoboSimian.

``simple`` is today's stiff slide model (the shipped ss policies' robot); ``simple-stiff`` is
the same physics under its own name, kept for when ``simple`` changes; ``simple-derived``
takes its servos and masses from the full robot's limbs (``robots/derive.py``)."""
from __future__ import annotations

from skatesim.description import Robot
from skatesim.robots.derive import derived_simple_params
from skatesim.robots import robosimian as full_robot  # the module: skatesim.robots.robosimian stays it
from skatesim.robots.simple import simple

ROBOTS = ("simple", "simple-stiff", "simple-derived", "robosimian")


def load_robot(name: str) -> Robot:
    """The robot description called ``name`` (ValueError naming the choices if unknown)."""
    if name in ("simple", "simple-stiff"):
        return simple(name)
    if name == "simple-derived":
        return simple(name, derived_simple_params(full_robot.robosimian()))
    if name == "robosimian":
        return full_robot.robosimian()
    raise ValueError(f"unknown robot '{name}'; choose one of {ROBOTS}")
