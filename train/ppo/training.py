"""``train()``: one run from a config (or its resume) into a run directory, held by this
process: config.yaml, environment.json, progress.csv, checkpoints, the averaged policy."""
from __future__ import annotations

from pathlib import Path

from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.ppo.averaging import write_averaged_policy
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.ppo.runner import SkateRunner, policy_device, torch_threads
from skatesim.train.runs.checkpoints import (check_compatible, check_same_networks, checkpoint_meta, checkpoint_path,
                                            checkpoints_newest_first, load_checkpoint, load_resume_checkpoint)
from skatesim.train.ppo.config_io import read_config, write_config
from skatesim.train.runs.progress import CSV_FIELDS, last_row, truncate_csv
from skatesim.train.runs.provenance import record_environment
from skatesim.train.runs.rundir import atomic_write_bytes, hold_run_dir
from skatesim.train.runs.rng import seed_everything


def train(cfg: TrainConfig | None, run_dir, resume: bool = False, quiet: bool = False,
          label: str | None = None, lock_wait_s: float = 0.0) -> dict:
    """Train (or resume) a run; returns a summary dict of the final iteration.
    ``label`` names the run in progress lines (default: system and task). The run
    directory is held by this process until it returns (another holder: wait
    up to ``lock_wait_s``, then :class:`~skatesim.train.runs.rundir.RunDirLocked`)."""
    run_dir = Path(run_dir)
    if resume and not (run_dir / "config.yaml").is_file():
        raise FileNotFoundError(f"nothing to resume in '{run_dir}': no config.yaml")
    with hold_run_dir(run_dir, wait_s=lock_wait_s):
        return _train_held(cfg, run_dir, resume, quiet, label)


def _train_held(cfg, run_dir: Path, resume: bool, quiet: bool, label) -> dict:
    loaded = init = None
    if resume:
        cfg = read_config(run_dir / "config.yaml")
        _, loaded = load_resume_checkpoint(run_dir)
    else:
        if checkpoints_newest_first(run_dir) or (run_dir / "checkpoints" / "latest.json").is_file():
            raise FileExistsError(f"run directory '{run_dir}' already has checkpoints; pass --resume or another --out")
        if cfg.init_from:  # checked before anything is written: a failed init leaves no run behind
            init = load_checkpoint(checkpoint_path(cfg.init_from))
            check_same_networks(checkpoint_meta(init), cfg.ppo.hidden_dims)
        write_config(cfg, run_dir / "config.yaml")
    record_environment(run_dir)  # beside the config: what a same-seed rerun elsewhere must match
    with torch_threads(cfg.torch_threads):
        return _train_configured(cfg, run_dir, loaded, init, quiet, label)


def _train_configured(cfg: TrainConfig, run_dir: Path, loaded: dict | None, init: dict | None, quiet: bool,
                      label) -> dict:
    csv_path = run_dir / "progress.csv"
    seed_everything(cfg.seed)
    env = SkateVecEnv(cfg.env.replace(seed=cfg.seed), device=policy_device(cfg.env))
    try:
        runner = SkateRunner(env, cfg, run_dir, quiet=quiet, label=label)
        if loaded is not None:
            check_compatible(checkpoint_meta(loaded), env.num_obs, env.num_actions)
            runner.restore(loaded)
            truncate_csv(csv_path, int(loaded["iter"]))
        elif init is not None:
            check_compatible(checkpoint_meta(init), env.num_obs, env.num_actions, what=f"{cfg.env.system} {cfg.env.task}")
            runner.load_networks(init)  # networks only: a fresh optimiser and step count
        if runner.current_learning_iteration == 0:
            atomic_write_bytes(csv_path, (",".join(CSV_FIELDS) + "\n").encode())
        remaining = cfg.iterations - runner.current_learning_iteration
        runner.set_scheduled_learning_rate(runner.current_learning_iteration)  # also after a restored optimiser
        if remaining > 0:
            runner.learn(remaining, init_at_random_ep_len=False)
    finally:
        env.close()
    if cfg.average_from is not None:  # also when a finished run is resumed: rewriting it is idempotent
        write_averaged_policy(run_dir, cfg, quiet=quiet)
    last = runner.logger.last_row or last_row(csv_path)  # a finished run resumed: its last row
    return {"run_dir": str(run_dir), "iterations": cfg.iterations, **last}
