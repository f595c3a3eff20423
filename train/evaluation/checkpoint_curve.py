"""A run's checkpoints evaluated one by one on the same terrains (issue 18): does training settle?

``skatesim eval-checkpoints --runs RUN [RUN ...] --out DIR`` evaluates every ``--every``-th
checkpoint of each run (and always its last) exactly as ``skatesim eval`` does, and writes
``curve.json``, ``curve.md`` and ``curve.png``: successes (mean return for a task without a
goal) against the run's own env steps, one line per run and their mean. Each checkpoint is a cell of ``sweep.run_cells`` (as in
``skatesim ablation``), kept in ``DIR/cells/`` as it finishes, so a killed command resumes and a
longer run adds only its new checkpoints.
"""
from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from skatesim.terrain import load_terrain_set
from skatesim.train.evaluation.sweep import Cell, run_cells
from skatesim.train.jobs.units import JobRunner
from skatesim.train.runs.checkpoints import checkpoint_meta, load_checkpoint
from skatesim.train.runs.figures import pyplot, save_figure
from skatesim.train.runs.rundir import atomic_write_bytes


@dataclass(frozen=True)
class CurveSettings:
    """How every checkpoint is evaluated (``skatesim eval``'s arguments)."""
    backend: str = "mujoco"
    episodes: int = 100
    terrains: str | None = None
    stochastic: bool = False
    seed: int = 0


def run_checkpoints(run_dir, every: int | None = None, start: int = 0) -> list[tuple[int, Path]]:
    """(iteration, path) of a run's checkpoints from ``start``: every ``every``-th iteration
    (all on disk if None) and always the last, in order."""
    ckdir = Path(run_dir) / "checkpoints"
    found = sorted((int(m.group(1)), p) for p in ckdir.glob("model_*.pt")
                   if (m := re.fullmatch(r"model_(\d+)\.pt", p.name)))
    if not found:
        raise FileNotFoundError(f"run '{run_dir}' has no checkpoints (no {ckdir}/model_*.pt)")
    last = found[-1][0]
    return [(it, p) for it, p in found if it >= start and (every is None or it % every == 0 or it == last)]


def checkpoint_curve(runs, out, settings: CurveSettings = CurveSettings(), every: int | None = None,
                     start: int = 0, jobs: int = 1, progress=None) -> dict:
    """Evaluate the checkpoints of ``runs`` (run directories) and write curve.json/.md/.png in ``out``.
    Each checkpoint is a cell of ``sweep.run_cells``, the route ablation and reproduce evaluate by
    (kept cells in ``out/cells``, terrain shards on Ray with ``jobs`` > 1); ``progress()`` is called
    as each cell ends. Returns curve.json's content."""
    out = Path(out)
    names = [Path(r).name for r in runs]
    if len(set(names)) != len(names):
        raise ValueError(f"runs must have distinct directory names, got {', '.join(names)}")
    terrain_sets = {}
    if settings.terrains is not None:
        index = Path(settings.terrains)
        terrain_sets["set"] = load_terrain_set(index / "index.json" if index.is_dir() else index)
        if settings.episodes > len(terrain_sets["set"]):
            raise ValueError(f"--episodes {settings.episodes} is more than the {len(terrain_sets['set'])} terrains "
                             f"of '{settings.terrains}' (one episode per terrain)")
    points, cells, paths = [], [], {}
    for run, name in zip(runs, names):
        for it, path in run_checkpoints(run, every, start):
            key = str(path.resolve())
            paths[key] = key
            points.append((name, it, checkpoint_meta(load_checkpoint(path)).env_steps))
            cells.append(Cell("checkpoint", f"{name}@{it}", None, key, settings.backend, episodes=settings.episodes,
                              seed=settings.seed, stochastic=settings.stochastic,
                              terrains="set" if terrain_sets else None))
    with JobRunner(num_cpus=jobs, in_process=jobs <= 1, what="checkpoints") as runner:
        records = run_cells(cells, paths, runner, terrain_sets, done_dir=out / "cells",
                            on_record=(lambda c, r: progress()) if progress else None)
    for cell, rec in zip(cells, records):
        if "error" in rec.metrics:  # not kept: a mended checkpoint or setting evaluates again
            (out / "cells" / f"{cell.key()}.json").unlink(missing_ok=True)
            raise ValueError(f"checkpoint '{cell.checkpoint}': {rec.metrics['error']}")
    curve = {**asdict(settings), "runs": {n: [] for n in names}}
    for (name, it, steps), rec in zip(points, records):
        m = rec.metrics
        curve["runs"][name].append({"iteration": it, "env_steps": steps, "successes": m.get("successes"),
                                    "episodes": m["episodes"], "mean_return": m["mean_return"],
                                    "diverged": m.get("diverged", 0), "divergence_reasons": m.get("divergence_reasons")})
    metric = curve["metric"] = "successes" if all(p["successes"] is not None for pts in curve["runs"].values()
                                                 for p in pts) else "mean_return"
    shared = sorted(set.intersection(*({p["iteration"] for p in pts} for pts in curve["runs"].values())))
    curve["mean"] = [{"iteration": it, metric: float(np.mean(
        [next(p[metric] for p in pts if p["iteration"] == it) for pts in curve["runs"].values()]))}
        for it in shared]
    atomic_write_bytes(out / "curve.json", json.dumps(curve, indent=1).encode())
    atomic_write_bytes(out / "curve.md", curve_markdown(curve).encode())
    curve_figure(curve, out)
    return curve


def curve_markdown(curve: dict) -> str:
    """The curve as a table: a row per run (and the mean), a column per checkpoint iteration."""
    its = sorted({p["iteration"] for pts in curve["runs"].values() for p in pts})
    mode = "sampled" if curve["stochastic"] else "deterministic"
    metric = curve["metric"]
    show = (lambda v: str(v)) if metric == "successes" else (lambda v: f"{v:.2f}")
    lines = [f"{metric.replace('_', ' ').capitalize()} of {curve['episodes']} episodes per checkpoint, {curve['backend']}, {mode}, "
             f"evaluation seed {curve['seed']}, terrains {curve['terrains'] or 'drawn by the run config'}.", "",
             "| run | " + " | ".join(f"it {it}" for it in its) + " |", "| --- |" + " --- |" * len(its)]
    for name, pts in curve["runs"].items():
        # a checkpoint with diverged episodes says how many beside its figure
        by = {p["iteration"]: show(p[metric]) + (f" ({p['diverged']} diverged)" if p.get("diverged") else "")
              for p in pts}
        lines.append(f"| {name} | " + " | ".join(by.get(it, "") for it in its) + " |")
    mean = {m["iteration"]: m[metric] for m in curve["mean"]}
    lines.append("| mean | " + " | ".join(f"{mean[it]:.1f}" if it in mean else "" for it in its) + " |")
    return "\n".join(lines) + "\n"


def curve_figure(curve: dict, out: Path) -> str:
    """``curve.png``: successes against env steps, a line per run and the mean over runs."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    metric, steps = curve["metric"], {}
    for name, pts in curve["runs"].items():
        ax.plot([p["env_steps"] / 1e6 for p in pts], [p[metric] for p in pts], "o-", ms=3, lw=1, label=name)
        steps.update({p["iteration"]: p["env_steps"] for p in pts})
    if len(curve["runs"]) > 1 and curve["mean"]:
        ax.plot([steps[m["iteration"]] / 1e6 for m in curve["mean"]], [m[metric] for m in curve["mean"]],
                "k-", lw=2.5, label="mean")
    ax.set_xlabel("env steps of the run (M)")
    if metric == "successes":
        ax.set_ylabel(f"successes / {curve['episodes']}")
        ax.set_ylim(0, curve["episodes"] * 1.05)
    else:
        ax.set_ylabel("mean return")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save_figure(fig, out / "curve.png")
    return "curve.png"
