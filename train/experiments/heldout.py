"""What the reproduction and the ablation evaluate on alike: the held-out skate-to-goal
terrain sets, sweep cells that must all succeed, and the open-loop gait as a unit."""
from __future__ import annotations

from pathlib import Path

from skatesim.envs.config import EnvConfig
from skatesim.terrain import generate_terrain_set, read_index
from skatesim.train.evaluation.evaluate import evaluate_gait
from skatesim.train.evaluation.results import Record
from skatesim.train.evaluation.sweep import Cell, run_cells
from skatesim.train.experiments.presets import ReproduceConfig
from skatesim.train.jobs.units import JobRunner


def heldout_terrain_set(directory: Path, rc: ReproduceConfig) -> Path:
    """Part 3's evaluation terrains (amplitude [0, 0.2] m, mu [0.5, 1], seeds unused in
    training), made in ``directory`` unless already there; returns its index.json."""
    return goal_terrain_set(directory, rc.goal_terrains, rc.goal_terrain_seed)


def goal_terrain_set(directory: Path, count: int, seed: int) -> Path:
    """``count`` terrains of the held-out distribution (amplitude [0, 0.2] m, mu [0.5, 1]) drawn
    with terrain seed ``seed``, made in ``directory`` unless already there; returns its index.json."""
    index = Path(directory) / "index.json"
    if not index.is_file() or not read_index(index).get("complete", True):  # none, or a kill cut it short
        generate_terrain_set(index.parent, count, seed, amplitude=(0.0, 0.2), friction=(0.5, 1.0))
    return index


def cells_or_raise(cells: list[Cell], runner: JobRunner, terrain_sets=None, done_dir=None,
                    root: Path | None = None) -> list[Record]:
    """The cells' records; the reproduction needs every number, so a failed cell stops it.
    With ``root``, a cell's checkpoint is a path relative to it (so its key, and its kept
    finished-cell file, survive the directory being moved or copied)."""
    where = {c.checkpoint: str(Path(root) / c.checkpoint) if root is not None else c.checkpoint for c in cells}
    records = run_cells(cells, where, runner, terrain_sets, done_dir=done_dir)
    for c, r in zip(cells, records):
        if "error" in r.metrics:
            raise RuntimeError(f"{c.policy} on {c.engine} ({c.kind}) failed: {r.metrics['error']}")
    return records


def gait_unit(cfg: EnvConfig, episodes: int, terrains) -> dict:
    """The open-loop gait's evaluation as a unit (``terrains``: a list of Terrain)."""
    return evaluate_gait(cfg, episodes=episodes, terrains=terrains)
