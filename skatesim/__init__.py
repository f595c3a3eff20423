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

# In a source checkout the sibling folders (backends/, robots/, terrain/, train/)
# are the subpackages skatesim.backends, ... (the build maps them so). When
# skatesim is imported straight from the checkout (the repo root on sys.path),
# let the package search the root too so the same names resolve.
_root = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
if _os.path.isfile(_os.path.join(_root, "pyproject.toml")) and _os.path.isdir(
    _os.path.join(_root, "backends")
):
    __path__.append(_root)  # type: ignore[name-defined]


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
