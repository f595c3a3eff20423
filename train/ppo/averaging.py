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

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import torch

from skatesim.train.ppo.config import TrainConfig
from skatesim.train.runs.checkpoints import (AVERAGED_NAME, CheckpointError, checkpoint_file, checkpoint_meta,
                                            checkpoints_newest_first, load_checkpoint, missing_checkpoints,
                                            saved_iteration)
from skatesim.train.runs.rundir import atomic_torch_save, atomic_write_bytes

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


def averaged_checkpoint(run_dir: Path, average_from: float, save_interval: int | None = None) -> dict:
    """A checkpoint whose actor and critic are the mean of the run's checkpoints saved from
    ``average_from`` of the way to its newest one on, every ``save_interval`` iterations (default:
    the interval the run saved at, from its newest checkpoint's config; train/ppo/averaging.py).
    The run is untouched."""
    run_dir = Path(run_dir)
    newest = next((p for p in checkpoints_newest_first(run_dir) if saved_iteration(p) >= 0), None)
    if newest is None:
        raise FileNotFoundError(f"run '{run_dir}' has no checkpoints to average (no checkpoints/model_<it>.pt)")
    last_ckpt = load_checkpoint(newest)
    if save_interval is None:
        save_interval = int(checkpoint_meta(last_ckpt).config["save_interval"])
    its = averaged_iterations(saved_iteration(newest), save_interval, average_from)
    missing = missing_checkpoints(run_dir, its)
    if missing:
        raise CheckpointError(f"cannot average run '{run_dir}' (average_from = {average_from}): it lacks "
                              f"{', '.join(p.name for p in missing)}, saved when it trained")
    # only the networks of all but the last: a checkpoint's resume state is most of its size
    kept = [{k: load_checkpoint(checkpoint_file(run_dir, i))[k] for k in NETWORKS} for i in its[:-1]]
    final = average_networks(kept + [last_ckpt])
    meta = replace(checkpoint_meta(final), averaged_iterations=tuple(its))
    final["infos"] = {**final["infos"], "skatesim": meta.to_dict()}
    return final


def write_average(run_dir: Path, out: Path, average_from: float, save_interval: int | None = None) -> list[int]:
    """Write the mean of the run's checkpoints (as :func:`averaged_checkpoint` picks them) to the
    checkpoint file ``out``; the run is untouched. Returns the iterations averaged."""
    final = averaged_checkpoint(Path(run_dir), average_from, save_interval)
    atomic_torch_save(final, Path(out))
    return list(checkpoint_meta(final).averaged_iterations)


def write_averaged_policy(run_dir: Path, cfg: TrainConfig, quiet: bool = False) -> Path:
    """Average the finished run's checkpoints from ``cfg.average_from`` on into
    ``checkpoints/averaged.pt`` and point latest.json at it."""
    final = averaged_checkpoint(run_dir, cfg.average_from, cfg.save_interval)
    its = list(checkpoint_meta(final).averaged_iterations)
    ckdir = run_dir / "checkpoints"
    atomic_torch_save(final, ckdir / AVERAGED_NAME)
    atomic_write_bytes(ckdir / "latest.json", json.dumps({"checkpoint": AVERAGED_NAME, "iteration": its[-1],
                                                          "averaged_iterations": its}).encode())
    if not quiet:
        print(f"[train] final policy: the mean of {len(its)} checkpoints (iterations {its[0]}..{its[-1]}, every "
              f"{cfg.save_interval}) in {ckdir / AVERAGED_NAME}", file=sys.stderr)
    return ckdir / AVERAGED_NAME
