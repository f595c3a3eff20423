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


def register_envs() -> None:
    """Register the Gymnasium ids (idempotent; ``import skatesim`` already did)."""
    try:
        import gymnasium  # noqa: F401

        from skatesim.envs.registration import register_all
    except ImportError:  # no Gymnasium installed: nothing to register with
        return
    register_all()


# Like ale_py and gymnasium_robotics: importing the package registers its ids
# (`gym.register_envs(skatesim)` then only keeps the import from looking unused).
# The ids point at entry-point strings, so torch and the simulators stay unloaded.
register_envs()
