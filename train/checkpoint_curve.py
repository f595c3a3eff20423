"""A run's checkpoints evaluated one by one on the same terrains (issue 18): does training settle?

``skatesim eval-checkpoints --runs RUN [RUN ...] --out DIR`` evaluates every ``--every``-th
checkpoint of each run (and always its last) exactly as ``skatesim eval`` does, and writes
``curve.json``, ``curve.md`` and ``curve.png``: successes (mean return for a task without a
goal) against the run's own env steps, one line per run and their mean. Each evaluation is kept in ``DIR/cells/`` as it finishes, so a
killed command resumes and a longer run adds only its new checkpoints.
"""
from __future__ import annotations

import json
import re
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from skatesim.train.runner import atomic_write_bytes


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


def _evaluate_one(path: str, s: CurveSettings) -> dict:
    from skatesim.train.evaluate import evaluate
    from skatesim.train.runner import checkpoint_meta, load_checkpoint

    res = evaluate(path, backend=s.backend, episodes=s.episodes, terrains=s.terrains, stochastic=s.stochastic,
                   seed=s.seed)
    steps = int(checkpoint_meta(load_checkpoint(path))["env_steps"])
    return {"env_steps": steps, "successes": res.get("successes"), "episodes": res["episodes"],
            "mean_return": res["mean_return"]}  # successes: None for a task without a goal


def checkpoint_curve(runs, out, settings: CurveSettings = CurveSettings(), every: int | None = None,
                     start: int = 0, jobs: int = 1, progress=None) -> dict:
    """Evaluate the checkpoints of ``runs`` (run directories) and write curve.json/.md/.png in ``out``;
    ``progress()`` is called as each evaluation ends. Returns curve.json's content."""
    out = Path(out)
    cells = out / "cells"
    cells.mkdir(parents=True, exist_ok=True)
    names = [Path(r).name for r in runs]
    if len(set(names)) != len(names):
        raise ValueError(f"runs must have distinct directory names, got {', '.join(names)}")
    todo, results = [], {}
    for run, name in zip(runs, names):
        for it, path in run_checkpoints(run, every, start):
            cell = cells / f"{name}_{it}.json"
            key = {"checkpoint": str(path.resolve()), **asdict(settings)}
            if cell.is_file() and (kept := json.loads(cell.read_text())).get("key") == key:
                results[(name, it)] = kept["value"]
                if progress:
                    progress()
            else:
                todo.append((name, it, path, cell, key))
    def finished(name, it, cell, key, value):
        atomic_write_bytes(cell, json.dumps({"key": key, "value": value}).encode())
        results[(name, it)] = value
        if progress:
            progress()

    if jobs <= 1 or len(todo) <= 1:  # in this process: no interpreter start per checkpoint
        for name, it, path, cell, key in todo:
            finished(name, it, cell, key, _evaluate_one(str(path), settings))
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            futures = [(name, it, cell, key, pool.submit(_evaluate_one, str(path), settings))
                       for name, it, path, cell, key in todo]
            for name, it, cell, key, fut in futures:
                finished(name, it, cell, key, fut.result())
    curve = {**asdict(settings), "runs": {n: [{"iteration": it, **results[(n2, it)]}
                                              for (n2, it) in sorted(results) if n2 == n] for n in names}}
    metric = curve["metric"] = "successes" if all(v["successes"] is not None for v in results.values()) \
        else "mean_return"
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
        by = {p["iteration"]: p[metric] for p in pts}
        lines.append(f"| {name} | " + " | ".join(show(by[it]) if it in by else "" for it in its) + " |")
    mean = {m["iteration"]: m[metric] for m in curve["mean"]}
    lines.append("| mean | " + " | ".join(f"{mean[it]:.1f}" if it in mean else "" for it in its) + " |")
    return "\n".join(lines) + "\n"


def curve_figure(curve: dict, out: Path) -> str:
    """``curve.png``: successes against env steps, a line per run and the mean over runs."""
    from skatesim.train.figures import _plt, _save

    plt = _plt()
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
    return _save(fig, plt, out, "curve.png")
