"""Train a skating policy with rsl_rl's OnPolicyRunner: run directory, CSV,
progress line with ETA, atomic checkpoints, resume and transfer.

A run directory holds:
    config.yaml        the TrainConfig (repeat the run with `skatesim train --config`)
    progress.csv       one row per iteration
    tb/                TensorBoard event files (rsl_rl's logger)
    checkpoints/       model_<it>.pt, written atomically; latest.json names the newest
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import random
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np
import torch
import yaml
from rsl_rl.runners import OnPolicyRunner

from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.config import TrainConfig

CSV_FIELDS = ("iteration", "env_steps", "wall_clock_s", "mean_return", "mean_length", "success_rate",
              "fell_rate", "diverged_resets", "steps_per_s")


class CheckpointError(ValueError):
    """A checkpoint that does not fit (another observation or action space) or is unreadable."""


def atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_torch_save(obj, path: Path) -> None:
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def load_checkpoint(path) -> dict:
    from skatesim import pretrained

    if pretrained.is_spec(path):  # pretrained:NAME, a policy shipped in the package
        return pretrained.checkpoint_dict(str(path))
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint '{path}' does not exist")
    try:
        return torch.load(path, weights_only=False, map_location="cpu")
    except Exception as e:  # a truncated or foreign file
        raise CheckpointError(f"checkpoint '{path}' cannot be read: {e}") from None


def checkpoint_meta(ckpt: dict) -> dict:
    infos = ckpt.get("infos") or {}
    if "skatesim" not in infos:
        raise CheckpointError("checkpoint has no skatesim metadata (not written by skatesim train)")
    return infos["skatesim"]


def check_compatible(meta: dict, num_obs: int, num_actions: int, what: str = "this environment") -> None:
    if meta["num_obs"] != num_obs or meta["num_actions"] != num_actions:
        raise CheckpointError(
            f"checkpoint for {meta['system']} {meta['task']} has observation shape ({meta['num_obs']},) and "
            f"action shape ({meta['num_actions']},), but {what} has observation shape ({num_obs},) and "
            f"action shape ({num_actions},)")


class SkateRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are atomic, carry skatesim metadata, and
    land in the run's checkpoints/ folder."""

    def __init__(self, env: SkateVecEnv, cfg: TrainConfig, run_dir: Path | None):
        self.skate_cfg = cfg
        self.run_dir = run_dir
        self.extra_state = {"env_steps": 0, "wall_clock_s": 0.0}
        log_dir = str(run_dir / "tb") if run_dir is not None else None
        with contextlib.redirect_stdout(io.StringIO()):
            super().__init__(env, cfg.rsl_rl_dict(), log_dir=log_dir, device="cpu")
        # rsl_rl would store the git diff of whatever repository holds its own install
        self.logger.git_status_repos = []

    def meta(self) -> dict:
        e = self.skate_cfg.env
        return {"system": e.system, "task": e.task, "num_obs": self.env.num_obs,
                "num_actions": self.env.num_actions, "iteration": self.current_learning_iteration,
                **self.extra_state, "config": self.skate_cfg.to_dict()}

    def save(self, path: str, infos: dict | None = None) -> None:
        if self.run_dir is None:
            return
        it = self.current_learning_iteration
        ckdir = self.run_dir / "checkpoints"
        ckdir.mkdir(parents=True, exist_ok=True)
        target = ckdir / f"model_{it}.pt"
        state = self.alg.save()
        state["iter"] = it
        state["infos"] = {**(infos or {}), "skatesim": self.meta()}
        atomic_torch_save(state, target)
        atomic_write_bytes(ckdir / "latest.json", json.dumps({"checkpoint": target.name, "iteration": it}).encode())


def latest_checkpoint(run_dir: Path) -> Path | None:
    pointer = Path(run_dir) / "checkpoints" / "latest.json"
    if not pointer.is_file():
        return None
    return pointer.parent / json.loads(pointer.read_text())["checkpoint"]


def _fmt_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def write_config(cfg: TrainConfig, path: Path) -> None:
    atomic_write_bytes(path, yaml.safe_dump(_plain(cfg.to_dict()), sort_keys=False).encode())


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def read_config(path: Path) -> TrainConfig:
    return TrainConfig.from_dict(yaml.safe_load(Path(path).read_text()))


def _truncate_csv(path: Path, last_iteration: int) -> None:
    if not path.is_file():
        return
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= last_iteration]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS)
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def train(cfg: TrainConfig, run_dir, resume: bool = False, quiet: bool = False, label: str | None = None) -> dict:
    """Train (or resume) a run; returns a summary dict of the final iteration.
    ``label`` names the run in progress lines (default: system and task)."""
    run_dir = Path(run_dir)
    ckpt = latest_checkpoint(run_dir)
    if resume:
        if ckpt is None:
            raise FileNotFoundError(f"nothing to resume in '{run_dir}': no checkpoints/latest.json")
        cfg = read_config(run_dir / "config.yaml")
    elif ckpt is not None:
        raise FileExistsError(f"run directory '{run_dir}' already has checkpoints; pass --resume or another --out")
    run_dir.mkdir(parents=True, exist_ok=True)
    write_config(cfg, run_dir / "config.yaml")
    seed_everything(cfg.seed)
    env = SkateVecEnv(cfg.env.replace(seed=cfg.seed))
    runner = SkateRunner(env, cfg, run_dir)

    csv_path = run_dir / "progress.csv"
    start_it = 0
    if resume:
        loaded = load_checkpoint(ckpt)
        meta = checkpoint_meta(loaded)
        check_compatible(meta, env.num_obs, env.num_actions)
        runner.alg.load(loaded, None, True)
        start_it = int(loaded["iter"]) + 1
        runner.extra_state = {"env_steps": meta["env_steps"], "wall_clock_s": meta["wall_clock_s"]}
        _truncate_csv(csv_path, int(loaded["iter"]))
    elif cfg.init_from:
        loaded = load_checkpoint(cfg.init_from)
        check_compatible(checkpoint_meta(loaded), env.num_obs, env.num_actions,
                         what=f"{cfg.env.system} {cfg.env.task}")
        # networks (and their normalisers) only: a fresh optimiser and step count
        runner.alg.load(loaded, {"actor": True, "critic": True, "optimizer": False, "iteration": False}, True)
    runner.current_learning_iteration = start_it
    if not csv_path.is_file() or start_it == 0:
        atomic_write_bytes(csv_path, (",".join(CSV_FIELDS) + "\n").encode())

    total_it = cfg.iterations
    returns, lengths, successes, falls = (deque(maxlen=100) for _ in range(4))
    t_start = time.perf_counter()
    wall0 = runner.extra_state["wall_clock_s"]
    steps_this_session = 0
    last = {}
    original_log = runner.logger.log

    def log_iteration(*args, **kwargs):
        nonlocal steps_this_session, last
        with contextlib.redirect_stdout(io.StringIO()):
            original_log(*args, **kwargs)
        it = kwargs["it"]
        for ep in env.completed:
            returns.extend(ep["return"].tolist())
            lengths.extend(ep["length"].tolist())
            successes.extend(ep["success"].tolist())
            falls.extend(ep["fell"].tolist())
        env.completed.clear()
        steps_this_session += cfg.steps_per_iteration
        runner.extra_state["env_steps"] += cfg.steps_per_iteration
        elapsed = time.perf_counter() - t_start
        runner.extra_state["wall_clock_s"] = wall0 + elapsed
        rate = steps_this_session / max(elapsed, 1e-9)
        mean = lambda d: float(np.mean(d)) if len(d) else float("nan")  # noqa: E731
        row = {"iteration": it, "env_steps": runner.extra_state["env_steps"],
               "wall_clock_s": round(runner.extra_state["wall_clock_s"], 3), "mean_return": mean(returns),
               "mean_length": mean(lengths),
               "success_rate": mean(successes) if cfg.env.task == "skate-to-goal" else "",
               "fell_rate": mean(falls), "diverged_resets": env.core.divergence_count,
               "steps_per_s": round(rate, 1)}
        with open(csv_path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=CSV_FIELDS).writerow(row)
        last = row
        if not quiet:
            eta = (total_it - it - 1) * elapsed / max(it + 1 - start_it, 1)
            succ = f" | success {row['success_rate']:.2f}" if cfg.env.task == "skate-to-goal" else ""
            print(f"[{label or f'{cfg.env.system} {cfg.env.task}'}] it {it + 1}/{total_it} | steps {row['env_steps']:,} | "
                  f"{rate:,.0f} steps/s | return {row['mean_return']:.2f} | len {row['mean_length']:.0f}{succ} | "
                  f"ETA {_fmt_eta(eta)}", flush=True)

    runner.logger.log = log_iteration
    remaining = total_it - start_it
    if remaining > 0:
        with contextlib.redirect_stdout(sys.stderr if quiet else sys.stdout):
            runner.learn(remaining, init_at_random_ep_len=False)
    env.close()
    if not last:  # nothing left to train (a finished run resumed): its last logged iteration
        last = _last_row(csv_path)
    return {"run_dir": str(run_dir), "iterations": total_it, **last}


def _last_row(csv_path: Path) -> dict:
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}

    def num(v):
        try:
            return int(v) if v.lstrip("-").isdigit() else float(v)
        except ValueError:
            return v
    return {k: num(v) for k, v in rows[-1].items()}
