"""The paper's three systems, one module each, found by name through :data:`REGISTRY`.

``SYSTEMS`` (the names), ``ROBOT_OF_SYSTEM``, ``IK_MODES``, ``DEFAULT_GOAL`` and
``check_system`` are the constants callers used before the systems were objects.
"""
from __future__ import annotations

from skatesim.systems.base import DEFAULT_GOAL, IK_MODES, REFERENCE_SLEWS, IKMode, ReferenceSlew, System, SystemName
from skatesim.systems.fs_cs import CartesianSystem
from skatesim.systems.fs_js import JointSystem
from skatesim.systems.ss import DerivedSimpleSystem, SimpleSystem

REGISTRY: dict[str, System] = {s.name: s for s in (SimpleSystem(), CartesianSystem(), JointSystem(), DerivedSimpleSystem())}
SYSTEMS: tuple[str, ...] = tuple(REGISTRY)
ROBOT_OF_SYSTEM = {name: s.robot for name, s in REGISTRY.items()}

__all__ = ["DEFAULT_GOAL", "IK_MODES", "IKMode", "REFERENCE_SLEWS", "REGISTRY", "ReferenceSlew", "ROBOT_OF_SYSTEM", "SYSTEMS", "System", "SystemName",
           "check_system", "get_system"]


def check_system(system: str) -> str:
    """``system`` if it is one of SYSTEMS; ValueError naming the choices otherwise."""
    if system not in REGISTRY:
        raise ValueError(f"unknown system '{system}'; choose one of {SYSTEMS}")
    return system


def get_system(name: str) -> System:
    """The system called ``name`` (ValueError naming the choices if unknown)."""
    return REGISTRY[check_system(name)]
