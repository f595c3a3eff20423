"""Training runs as units of work (see ``jobs.py``). A unit on the driver's host trains in
the run directory itself, so a killed reproduction resumes its runs from their last
checkpoints; a unit on another node (no shared filesystem is assumed) trains in a scratch
directory of its worker and comes back to the driver as bytes, which writes it.
``SKATESIM_SCRATCH`` sends every unit to a scratch directory there.

A finished run leaves ``<run dir>/../.done/<name>.json`` (its summary, written by the
driver after the run directory is in place): a killed driver that starts again skips
it. A run directory without that mark (one a kill interrupted in process, or written
by an earlier skatesim) is sent along to its unit, which resumes it from its last
checkpoint.
"""
from __future__ import annotations

import json
import os
import socket
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from skatesim.train.ppo.config import TrainConfig
from skatesim.train.ppo.config_io import write_config
from skatesim.train.ppo.training import train
from skatesim.train.jobs.units import ENGINE_STEP_COST, JobRunner, Unit, pack_dir, unit_resources, unpack_dir
from skatesim.train.runs.checkpoints import checkpoint_path
from skatesim.train.runs.rundir import atomic_write_bytes

SCRATCH_ENV = "SKATESIM_SCRATCH"  # where units train (default: the worker's temporary directory)


def _done_mark(run_dir: Path) -> Path:
    return run_dir.parent / ".done" / f"{run_dir.name}.json"


def _train_here(cfg: TrainConfig, run: Path, name: str) -> dict:
    """Train (or resume) ``run`` in this process; the summary gains this attempt's wall-clock."""
    t0 = time.perf_counter()
    # any checkpoint, even one a kill left without latest.json: train falls back to the newest intact one
    summary = train(cfg, run, resume=any((run / "checkpoints").glob("model_*.pt")), quiet=False, label=name)
    return {**summary.to_dict(), "session_wall_s": time.perf_counter() - t0}  # the done mark's JSON


def train_unit(name: str, cfg: TrainConfig, init_checkpoint: bytes | None, previous: bytes | None,
               home: tuple[str, str] | None = None) -> tuple[dict, bytes | None]:
    """Train one run and return its summary and the packed run directory. ``home`` is
    (the driver's host name, the run directory there): on that host the run trains in place
    (resuming its checkpoints) and no bytes come back; elsewhere, or with ``SKATESIM_SCRATCH``
    set, it trains in a scratch directory, resuming ``previous`` (a packed run directory)."""
    scratch = os.environ.get(SCRATCH_ENV) or None
    if home is not None and not scratch and socket.gethostname() == home[0]:
        return _train_here(cfg, Path(home[1]), name), None
    if scratch:
        Path(scratch).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="skatesim-run-", dir=scratch) as tmp:
        run = Path(tmp) / name
        if previous is not None:
            unpack_dir(previous, run)
        local = cfg
        if init_checkpoint is not None:  # the source policy, as bytes: no shared filesystem
            src = Path(tmp) / "init" / Path(cfg.init_from).name
            src.parent.mkdir()
            src.write_bytes(init_checkpoint)
            local = replace(cfg, init_from=str(src))
        summary = _train_here(local, run, name)
        if local is not cfg:
            write_config(cfg, run / "config.yaml")  # the run names its source as the driver knows it
        return summary, pack_dir(run)


def train_runs(jobs: list[tuple[Path, TrainConfig]], runner: JobRunner) -> list[dict]:
    """Independent runs as units on ``runner``; summaries in job order. Finished runs are not
    trained again; each run directory is written by this process as its unit returns."""
    summaries: list[dict | None] = [None] * len(jobs)
    units, index = [], []
    for k, (run_dir, cfg) in enumerate(jobs):
        run_dir = Path(run_dir)
        mark = _done_mark(run_dir)
        if mark.is_file():
            summaries[k] = json.loads(mark.read_text())
            continue
        env, torch_threads = cfg.env, cfg.torch_threads
        if not runner.in_process:  # one unit per CPU: a run steps its batch and its networks on one thread
            env, torch_threads = env.replace(num_threads=1, num_workers=1), 1
        # a unit may run in another working directory (a cluster started elsewhere): it gets its
        # source checkpoint's absolute path, and the run records that
        init_from = str(Path(cfg.init_from).resolve()) if cfg.init_from else None
        cfg_k = replace(cfg, env=env, torch_threads=torch_threads, init_from=init_from)
        init = checkpoint_path(init_from).read_bytes() if init_from else None  # a file or a run directory
        previous = pack_dir(run_dir) if run_dir.is_dir() else None
        res = unit_resources(env.backend, threads=env.num_threads or 1)
        home = (socket.gethostname(), str(run_dir.resolve()))
        units.append(Unit(f"train {run_dir.name}", train_unit, (run_dir.name, cfg_k, init, previous, home),
                          cost=cfg.total_steps * ENGINE_STEP_COST.get(env.backend, 1.0), **res))
        index.append(k)

    def arrived(i, outcome):
        k = index[i]
        run_dir = Path(jobs[k][0])
        summary, packed = outcome.value
        summary = {**summary, "run_dir": str(run_dir)}
        if packed is not None:  # trained on another node: its directory comes back as bytes
            unpack_dir(packed, run_dir)
        mark = _done_mark(run_dir)
        mark.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(mark, json.dumps(summary).encode())
        summaries[k] = summary

    if units:
        runner.run(units, on_result=arrived)
    return summaries
