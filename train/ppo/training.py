"""``train()``: one run from a config (or its resume) into a run directory, held by this
process: config.yaml, environment.json, progress.csv, checkpoints, the averaged policy."""
from __future__ import annotations

from dataclasses import dataclass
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


@dataclass(frozen=True)
class TrainingSummary:
    """A run's last iteration as ``train()`` ends it: its progress.csv row (``CSV_FIELDS``), with the
    run directory and the run's length in iterations. The row's fields are None only for a run
    that has no row (a finished run resumed after its progress.csv was lost)."""

    run_dir: str
    iterations: int
    iteration: int | None = None  # 0-based, of the last update
    env_steps: int | None = None
    wall_clock_s: float | None = None
    mean_return: float | None = None
    mean_length: float | None = None
    success_rate: float | None = None  # None also where the task has no success (the CSV's empty cell)
    fell_rate: float | None = None
    diverged_resets: int | None = None
    steps_per_s: float | None = None

    @classmethod
    def from_row(cls, run_dir: Path, iterations: int, row: dict) -> "TrainingSummary":
        """The summary of a progress row (the logger's, or progress.csv's parsed by ``last_row``)."""
        if not row:
            return cls(str(run_dir), iterations)
        success = row["success_rate"]
        return cls(str(run_dir), iterations, iteration=int(row["iteration"]), env_steps=int(row["env_steps"]),
                   wall_clock_s=float(row["wall_clock_s"]), mean_return=float(row["mean_return"]),
                   mean_length=float(row["mean_length"]), success_rate=None if success == "" else float(success),
                   fell_rate=float(row["fell_rate"]), diverged_resets=int(row["diverged_resets"]),
                   steps_per_s=float(row["steps_per_s"]))

    def to_dict(self) -> dict:
        """The summary as plain data, the layout ``skatesim train`` prints and the jobs' done marks
        hold: the row's keys in the CSV's order, ``""`` for no success rate, as the CSV writes it."""
        d: dict = {"run_dir": self.run_dir, "iterations": self.iterations}
        if self.iteration is None:
            return d
        row = {k: getattr(self, k) for k in CSV_FIELDS}
        return {**d, **row, "success_rate": "" if self.success_rate is None else self.success_rate}


def train(cfg: TrainConfig | None, run_dir, resume: bool = False, quiet: bool = False,
          label: str | None = None, lock_wait_s: float = 0.0) -> TrainingSummary:
    """Train (or resume) a run; returns the summary of its final iteration.
    ``label`` names the run in progress lines (default: system and task). The run
    directory is held by this process until it returns (another holder: wait
    up to ``lock_wait_s``, then :class:`~skatesim.train.runs.rundir.RunDirLocked`)."""
    run_dir = Path(run_dir)
    if resume and not (run_dir / "config.yaml").is_file():
        raise FileNotFoundError(f"nothing to resume in '{run_dir}': no config.yaml")
    with hold_run_dir(run_dir, wait_s=lock_wait_s):
        return _train_held(cfg, run_dir, resume, quiet, label)


def _train_held(cfg, run_dir: Path, resume: bool, quiet: bool, label) -> TrainingSummary:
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
                      label) -> TrainingSummary:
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
    return TrainingSummary.from_row(run_dir, cfg.iterations, last)
