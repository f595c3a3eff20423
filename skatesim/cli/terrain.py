"""``skatesim terrain generate | mesh | show``: the commands live beside the terrain code
(terrain/cli.py, which also runs standalone); this registers them (each leaf sets its own ``func``)."""
from __future__ import annotations

import argparse

from skatesim.terrain.cli import add_terrain_commands


def register(sub) -> argparse.ArgumentParser:
    return add_terrain_commands(sub)

