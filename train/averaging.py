"""Weight averaging: a run's final policy as the mean of the weights it saved late in training.

The second stage of ``staged`` does not settle: a seed's held-out count moves by up to 16
points from one checkpoint to the next, even under a learning rate annealed to zero (see
docs/results-2026-12-14/NOTES.md). Averaging the weights the run passed through (stochastic
weight averaging, Izmailov et al. 2018) takes the centre of the region the updates wander in,
rather than wherever the last update happened to stop.

``TrainConfig.average_from = f`` (a fraction in [0, 1)) averages, when training ends, the
checkpoints the run saved from iteration ``ceil(f * last)`` on (every ``save_interval``
iterations, and the last), each with equal weight. The actor's and critic's weights are
averaged; the observation normalisers are the last checkpoint's (their statistics have
settled by then; averaging them would mix scales). The result is ``checkpoints/averaged.pt``,
a checkpoint like any other, and ``latest.json`` names it, so evaluation, export, transfer
(``--init-from``) and the ablation all take the averaged policy as the run's final one.
The ``model_<it>.pt`` files stay as trained.
"""
from __future__ import annotations

import math
from pathlib import Path

import torch

AVERAGED_NAME = "averaged.pt"
NETWORKS = ("actor_state_dict", "critic_state_dict")


def averaged_iterations(last_iteration: int, save_interval: int, average_from: float) -> list[int]:
    """The iterations whose checkpoints are averaged: those saved (every ``save_interval``,
    and ``last_iteration``) from ``ceil(average_from * last_iteration)`` on."""
    if not 0.0 <= average_from < 1.0:
        raise ValueError(f"average_from = {average_from} must lie in [0, 1)")
    first = math.ceil(average_from * last_iteration)
    its = [i for i in range(first, last_iteration + 1) if i % save_interval == 0]
    return its if its and its[-1] == last_iteration else its + [last_iteration]


def average_networks(checkpoints: list[dict]) -> dict:
    """The last checkpoint with its actor's and critic's weights the mean over ``checkpoints``
    (its observation normalisers, optimiser and counters kept as they are)."""
    if not checkpoints:
        raise ValueError("no checkpoints to average")
    last = checkpoints[-1]
    out = dict(last)
    for part in NETWORKS:
        names = set(last[part])
        for c in checkpoints[:-1]:
            if set(c[part]) != names:
                raise ValueError(f"checkpoints to average have different '{part}' entries")
        out[part] = {name: (t if "obs_normalizer" in name or not t.is_floating_point()
                            else torch.stack([c[part][name] for c in checkpoints]).mean(dim=0))
                     for name, t in last[part].items()}
    return out


def checkpoint_file(run_dir: Path, iteration: int) -> Path:
    return Path(run_dir) / "checkpoints" / f"model_{iteration}.pt"


def missing_checkpoints(run_dir: Path, iterations: list[int]) -> list[Path]:
    """The checkpoints of ``iterations`` that the run directory lacks."""
    return [p for p in (checkpoint_file(run_dir, i) for i in iterations) if not p.is_file()]
