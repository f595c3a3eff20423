"""Where a quick-reproduction row's numbers come from: the shipped policies it evaluates,
the live training, or the full run's curves (the shipped progress.csv files)."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from skatesim import pretrained

SS, FSCS, FSJS = "straight_ss_mujoco_paper", "straight_fs-cs_mujoco_paper", "straight_fs-js_mujoco_paper"
TRANSFER, GOAL = "transfer_ss-to-fs-cs_mujoco_paper", "goal_fs-cs_mujoco_paper"
GOAL_PYBULLET = "goal_fs-cs_pybullet_paper"  # the same recipe trained in PyBullet (the full run's part 5)
TRAINED_NOW = "trained now"
SHIPPED = "shipped policy, evaluated now"


def full_run_source() -> str:
    """'curve from the full run of <date>, commit <sha>', from the shipped ss manifest."""
    m = pretrained.manifest(SS)
    return f"curve from the full run of {m['exported'][:10]}, commit {(m['commit'] or '?')[:7]}"


def shipped(name: str) -> bool:
    """Whether this build ships policy ``name``."""
    return name in pretrained.names()


def read_curve(path: Path) -> dict:
    """A run's progress.csv columns as floats (empty cells and 'nan' as NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) if r[k] not in ("", "nan") else math.nan for r in rows]
            for k in ("iteration", "env_steps", "wall_clock_s", "mean_return", "mean_length", "steps_per_s")}


def full_curve(name: str) -> dict:
    """The full run's training curve of shipped policy ``name`` (its shipped progress.csv)."""
    return read_curve(pretrained.curve_path(name))
