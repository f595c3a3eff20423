"""rsl_rl's Logger with skatesim's output: a progress.csv row, one progress line and
rsl_rl's TensorBoard scalars per iteration."""
from __future__ import annotations

import contextlib
import csv
import errno
import math
import threading
import time
from collections import deque
from pathlib import Path
import numpy as np
import torch
from rsl_rl.utils.logger import Logger

from skatesim.progress import format_eta
from skatesim.train.runs.progress import CSV_FIELDS

EPISODE_STATS = ("return", "length", "success", "fell")  # the CSV's running means, last 100 episodes


def _event_writers(writer) -> list:
    """The tensorboard EventFileWriters behind a SummaryWriter (none for another writer)."""
    return [fw.event_writer for fw in (getattr(writer, "all_writers", None) or {}).values()
            if hasattr(fw, "event_writer")]


def writer_failure(writer) -> tuple[BaseException, str] | None:
    """(exception, event file) of a TensorBoard writer thread that died writing its file, else None."""
    for ew in _event_writers(writer):
        worker = getattr(getattr(ew, "_async_writer", None), "_worker", None)
        if getattr(worker, "exception", None) is not None:
            return worker.exception, getattr(ew, "_file_name", ew.get_logdir())
    return None


@contextlib.contextmanager
def tensorboard_errors(logger: Logger):
    """Turn a TensorBoard write failure, raised in the block or left by the writer's thread,
    into one OSError naming the event file (the CLI prints it as one line)."""
    try:
        yield
        failed = writer_failure(logger.writer)
    except OSError as e:  # the writer's own write, or its thread's failure raised again here
        failed = writer_failure(logger.writer) or (e, getattr(logger, "log_dir", None) or "the TensorBoard log")
    if failed is not None:
        e, where = failed
        raise OSError(getattr(e, "errno", None) or errno.EIO, f"TensorBoard event file could not be written "
                      f"({type(e).__name__}: {' '.join(str(e).split())})", str(where)) from None


def quiet_writer_threads() -> None:
    """Keep a dying TensorBoard writer thread from printing its traceback: its failure reaches
    the user once, from :func:`tensorboard_errors`. Other threads' failures print as before."""
    previous = threading.excepthook
    if getattr(previous, "skatesim_quiet", False):
        return

    def hook(args):
        if type(args.thread).__name__ != "_AsyncWriterThread":
            previous(args)
    hook.skatesim_quiet = True
    threading.excepthook = hook


class SkateLogger(Logger):
    """rsl_rl's Logger with skatesim's output: per iteration a progress.csv row,
    one progress line and the TensorBoard scalars, no console block; no git diff
    of the library's own install (the run's config.yaml records what made it)."""

    def __init__(self, runner, log_dir: str | None, quiet: bool, label: str):
        super().__init__(log_dir=log_dir, cfg=runner.cfg, env_cfg=runner.env.cfg, num_envs=runner.env.num_envs,
                         is_distributed=runner.is_distributed, gpu_world_size=runner.gpu_world_size,
                         gpu_global_rank=runner.gpu_global_rank, device=runner.device)
        self.runner = runner
        self.quiet, self.label = quiet, label
        self.episodes = {k: deque(maxlen=100) for k in EPISODE_STATS}
        self.csv_path = Path(log_dir).parent / "progress.csv" if log_dir is not None else None
        self.last_row: dict = {}
        self.session_start = time.perf_counter()
        self.session_steps = 0
        self.session_first_it: int | None = None
        self.wall_at_start = 0.0

    def _store_code_state(self) -> list[str]:
        return []

    def init_logging_writer(self) -> None:
        """rsl_rl's TensorBoard writer, its failures (a full disk) as one OSError naming the file."""
        quiet_writer_threads()
        with tensorboard_errors(self):
            super().init_logging_writer()

    def stop_logging_writer(self) -> None:
        """Flush the TensorBoard file (rsl_rl leaves a SummaryWriter to its thread): a failure is raised here."""
        super().stop_logging_writer()
        if self.writer is not None and hasattr(self.writer, "flush"):
            with tensorboard_errors(self):
                self.writer.flush()

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float,
            loss_dict: dict, learning_rate: float, action_std: torch.Tensor, rnd_weight=None, **_) -> None:
        """Record an iteration: a progress.csv row, TensorBoard scalars, a progress line unless quiet."""
        env, r = self.runner.env, self.runner
        r.set_scheduled_learning_rate(it + 1)  # the next update's rate: rsl_rl's loop has no hook before update
        for ep in env.completed:
            for k in EPISODE_STATS:
                self.episodes[k].extend(ep[k].tolist())
        env.completed.clear()
        if self.writer is None:
            self.ep_extras.clear()
            return
        cfg = r.skate_cfg
        if self.session_first_it is None:
            self.session_first_it = it
            self.wall_at_start = r.extra_state["wall_clock_s"]
        self.session_steps += cfg.steps_per_iteration
        r.extra_state["env_steps"] += cfg.steps_per_iteration
        elapsed = time.perf_counter() - self.session_start
        r.extra_state["wall_clock_s"] = self.wall_at_start + elapsed
        rate = self.session_steps / max(elapsed, 1e-9)
        mean = {k: float(np.mean(d)) if len(d) else float("nan") for k, d in self.episodes.items()}
        goal_task = cfg.env.task_type.has_success
        row = {"iteration": it, "env_steps": r.extra_state["env_steps"],
               "wall_clock_s": round(r.extra_state["wall_clock_s"], 3), "mean_return": mean["return"],
               "mean_length": mean["length"], "success_rate": mean["success"] if goal_task else "",
               "fell_rate": mean["fell"], "diverged_resets": env.core.divergence_count,
               "steps_per_s": round(rate, 1)}
        try:
            with open(self.csv_path, "a", newline="") as f:
                csv.DictWriter(f, fieldnames=CSV_FIELDS, lineterminator="\n").writerow(row)
        except OSError as e:  # a full disk: one line naming the file (a partial row is dropped on resume)
            raise OSError(e.errno, e.strerror, str(self.csv_path)) from None
        self.last_row = row
        with tensorboard_errors(self):
            self._scalars(it, loss_dict, learning_rate, action_std, rate, mean)
        if not self.quiet:
            eta = (total_it - it - 1) * elapsed / max(it + 1 - self.session_first_it, 1)
            succ = f" | success {row['success_rate']:.2f}" if goal_task else ""
            print(f"[{self.label}] it {it + 1}/{total_it} | steps {row['env_steps']:,} | "
                  f"{rate:,.0f} steps/s | return {row['mean_return']:.2f} | len {row['mean_length']:.0f}{succ} | "
                  f"ETA {format_eta(eta)}", flush=True)

    def _scalars(self, it, loss_dict, learning_rate, action_std, rate, mean) -> None:
        """The TensorBoard scalars rsl_rl's own log writes, under its names."""
        w = self.writer
        for ep_info in self.ep_extras:
            for key, value in ep_info.items():
                w.add_scalar(key if "/" in key else f"Episode/{key}", float(value), it)
        self.ep_extras.clear()
        for key, value in loss_dict.items():
            w.add_scalar(f"Loss/{key}", value, it)
        w.add_scalar("Loss/learning_rate", learning_rate, it)
        w.add_scalar("Policy/mean_std", action_std.mean().item(), it)
        w.add_scalar("Perf/total_fps", rate, it)
        if math.isfinite(mean["return"]):
            w.add_scalar("Train/mean_reward", mean["return"], it)
            w.add_scalar("Train/mean_episode_length", mean["length"], it)

    def get_state(self) -> dict:
        """The episode statistics behind the CSV's running means."""
        return {k: list(d) for k, d in self.episodes.items()}

    def set_state(self, state: dict) -> None:
        """Put back what :meth:`get_state` returned."""
        for k in EPISODE_STATS:
            self.episodes[k].clear()
            self.episodes[k].extend(state[k])
