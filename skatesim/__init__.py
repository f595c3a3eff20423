"""skatesim: training a skating quadruped in task space vs joint space.

Kept light on purpose: importing a backend or a robot must not pull in the
environments, torch or the CLI. Gymnasium ids are registered by entry-point
strings only.
"""
from __future__ import annotations

import os as _os

__version__ = "0.1.0"

# MuJoCo picks its OpenGL platform when first imported; without a screen it
# needs EGL (or OSMesa). Set before any backend imports mujoco.
_os.environ.setdefault("MUJOCO_GL", "egl")

GYM_IDS: dict[str, dict] = {}


def register_envs() -> None:
    """Register the Gymnasium ids (idempotent); envs are built lazily."""
    try:
        from skatesim.envs.registration import register_all
    except ImportError:  # envs not present in this build
        return
    register_all()
