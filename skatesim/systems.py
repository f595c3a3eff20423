"""The paper's three systems and how each names its robot and action layer."""
from __future__ import annotations

SYSTEMS = ("ss", "fs-cs", "fs-js")
ROBOT_OF_SYSTEM = {"ss": "simple", "fs-cs": "robosimian", "fs-js": "robosimian"}


def check_system(system: str) -> str:
    if system not in SYSTEMS:
        raise ValueError(f"unknown system '{system}'; choose one of {SYSTEMS}")
    return system
