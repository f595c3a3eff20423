"""Train a skating policy with rsl_rl's OnPolicyRunner: run directory, CSV,
progress line with ETA, atomic checkpoints, exact resume and transfer.

A run directory holds:
    config.yaml        the TrainConfig (repeat the run with `skatesim train --config`)
    progress.csv       one row per iteration
    tb/                TensorBoard event files (rsl_rl's writer)
    checkpoints/       model_<it>.pt, written atomically; latest.json names the newest
                       (or averaged.pt, the final policy of a run with average_from)
    .lock              held (fcntl.flock) by the one process working in the directory

rsl_rl is extended, never patched: :class:`SkateRunner` subclasses
OnPolicyRunner (checkpoints, quiet construction) and installs
:class:`SkateLogger`, a subclass of rsl_rl's Logger whose ``log`` writes the
CSV row, the progress line and the TensorBoard scalars.

A checkpoint holds plain data only (tensors, numbers, strings, lists, dicts),
so it loads with ``torch.load(weights_only=True)``: a file from someone else
cannot run code. Besides the networks and the optimiser it holds everything a
later iteration depends on (``resume``: the RNG streams, the environments'
state, the episode statistics), so a resumed run continues the uninterrupted
one (bit for bit on MuJoCo; see README "What is safe").
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import math
import pickle
import random
import sys
import time
from collections import deque
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
import yaml
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils.logger import Logger
from rsl_rl.utils.utils import resolve_class

from skatesim.envs.config import EnvConfig
from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.averaging import AVERAGED_NAME, NETWORKS, average_networks, averaged_iterations, \
    checkpoint_file, missing_checkpoints
from skatesim.train.config import PPOConfig, TrainConfig
from skatesim.train.provenance import record_environment
from skatesim.train.rundir import atomic_torch_save, atomic_write_bytes, hold_run_dir
from skatesim.validation import plain

log = logging.getLogger("skatesim.train")

CSV_FIELDS = ("iteration", "env_steps", "wall_clock_s", "mean_return", "mean_length", "success_rate",
              "fell_rate", "diverged_resets", "steps_per_s")
EPISODE_STATS = ("return", "length", "success", "fell")  # the CSV's running means, last 100 episodes
META_KEYS = ("system", "task", "num_obs", "num_actions", "iteration", "env_steps", "wall_clock_s", "config")


class CheckpointError(ValueError):
    """A checkpoint that does not fit (another observation or action space) or is unreadable."""


class ConfigError(ValueError):
    """A config.yaml that is unreadable, incomplete or names unknown settings."""


# -- checkpoints -------------------------------------------------------------
def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's global and torch's random streams."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def load_checkpoint(path) -> dict:
    """A skatesim checkpoint, loaded as plain data only (``weights_only=True``:
    a pickled object is refused, never run) and checked: its structure, and
    that every network tensor is finite. ``pretrained:NAME`` is a policy shipped
    in the package."""
    from skatesim import pretrained

    if pretrained.is_spec(path):
        ckpt = pretrained.checkpoint_dict(str(path))
        _check_structure(Path(str(path)), ckpt)
        return ckpt
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint '{path}' does not exist")
    try:
        ckpt = torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as e:
        # torch words every failure "Weights only load failed"; its detail line says which:
        # a GLOBAL (a class or function to call) is an object refused unloaded, anything
        # else is bytes that are no checkpoint at all
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        detail = next((ln for ln in lines if "GLOBAL" in ln), None)
        if detail is None:
            why = next((ln for ln in lines if "operand" in ln.lower()), lines[0] if lines else type(e).__name__)
            raise CheckpointError(f"checkpoint '{path}' cannot be read (not a checkpoint: {why})") from None
        raise CheckpointError(f"checkpoint '{path}' holds more than plain data (tensors, numbers, strings) "
                              f"and is refused unloaded: {detail}") from None
    except Exception as e:  # noqa: BLE001 - a truncated or foreign file, whatever torch raises
        raise CheckpointError(f"checkpoint '{path}' cannot be read ({type(e).__name__}: {e})") from None
    _check_structure(path, ckpt)
    return ckpt


def _check_structure(path: Path, ckpt) -> None:
    def bad(why: str):
        raise CheckpointError(f"checkpoint '{path}' {why}")

    if not isinstance(ckpt, dict):
        bad(f"holds a {type(ckpt).__name__}, not a checkpoint dict")
    for key in ("actor_state_dict", "critic_state_dict"):
        sd = ckpt.get(key)
        if not isinstance(sd, dict) or not sd:
            bad(f"has no '{key}' (not an rsl_rl checkpoint)")
        for name, t in sd.items():
            if not isinstance(t, torch.Tensor):
                bad(f"'{key}' entry '{name}' is a {type(t).__name__}, not a tensor")
            if t.is_floating_point() and not torch.isfinite(t).all():
                bad(f"tensor '{key}.{name}' holds NaN or infinite values")
    if not isinstance(ckpt.get("iter"), int):
        from skatesim import pretrained

        beside = path.parent / pretrained.MANIFEST
        bad("has no integer 'iter'" + (f" (a shipped policy's weights, beside its {beside.name}: only the package's own "
                                       "are read whole, as pretrained:NAME; see skatesim pretrained list)"
                                       if beside.is_file() else ""))


def checkpoint_meta(ckpt: dict) -> dict:
    """The skatesim metadata a checkpoint carries (config, sizes, counters)."""
    infos = ckpt.get("infos") or {}
    meta = infos.get("skatesim") if isinstance(infos, dict) else None
    if not isinstance(meta, dict):
        raise CheckpointError("checkpoint has no skatesim metadata (not written by skatesim train)")
    missing = [k for k in META_KEYS if k not in meta]
    if missing:
        raise CheckpointError(f"checkpoint's skatesim metadata lacks {missing}")
    return meta


def check_compatible(meta: dict, num_obs: int, num_actions: int, what: str = "this environment") -> None:
    """Refuse a checkpoint made for other observation or action sizes."""
    if meta["num_obs"] != num_obs or meta["num_actions"] != num_actions:
        raise CheckpointError(
            f"checkpoint for {meta['system']} {meta['task']} has observation shape ({meta['num_obs']},) and "
            f"action shape ({meta['num_actions']},), but {what} has observation shape ({num_obs},) and "
            f"action shape ({num_actions},)")


def check_same_networks(meta: dict, hidden_dims) -> None:
    """Refuse to start a run from a checkpoint whose networks have other hidden layers (a
    ``wide`` run's 2 x 256 into a 2 x 64 run): said before anything is written, with the fix."""
    theirs = (meta["config"].get("ppo") or {}).get("hidden_dims")
    if theirs is not None and tuple(theirs) != tuple(hidden_dims):
        raise CheckpointError(
            f"checkpoint's networks have hidden layers {list(theirs)}, but this run's have {list(hidden_dims)}: "
            f"pass --set ppo.hidden_dims={list(theirs)} (or a recipe with those networks) to continue it")


def checkpoint_path(path) -> Path:
    """A checkpoint file, a run directory or its ``checkpoints/`` folder (the latest
    checkpoint), or ``pretrained:NAME`` (a policy shipped in the package)."""
    from skatesim import pretrained

    if pretrained.is_spec(path):
        return Path(pretrained.PREFIX + pretrained.folder(str(path)).name)
    p = Path(path)
    shipped = p if p.is_dir() else p.parent
    if (shipped / pretrained.MANIFEST).is_file() and shipped.resolve().parent == pretrained.ROOT.resolve():
        # a shipped policy's folder or its weights file: its weights alone are no checkpoint
        return Path(pretrained.PREFIX + shipped.name)
    if p.is_dir():
        # RUN/checkpoints holds latest.json itself: its run is the parent
        latest = latest_checkpoint(p.parent if (p / "latest.json").is_file() else p)
        if latest is None:
            numbered = sorted(p.glob("model_*.pt"), key=lambda f: int(f.stem.split("_")[-1])
                              if f.stem.split("_")[-1].isdigit() else -1)
            if not numbered:
                raise FileNotFoundError(f"'{p}' is neither a run directory nor a checkpoints folder: "
                                        "no checkpoints/latest.json, latest.json or model_*.pt")
            latest = numbered[-1]
        return latest
    return p


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint ``checkpoints/latest.json`` names (None if there is none)."""
    pointer = Path(run_dir) / "checkpoints" / "latest.json"
    if not pointer.is_file():
        return None
    try:
        return pointer.parent / json.loads(pointer.read_text())["checkpoint"]
    except (ValueError, KeyError, TypeError) as e:
        raise CheckpointError(f"'{pointer}' is unreadable ({type(e).__name__}: {e})") from None


def _saved_iteration(p: Path) -> int:
    """The iteration of a ``model_<it>.pt`` file; -1 for any other name."""
    try:
        return int(p.stem.split("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def _checkpoints_newest_first(run_dir: Path) -> list[Path]:
    return sorted((Path(run_dir) / "checkpoints").glob("model_*.pt"), key=_saved_iteration, reverse=True)


def load_resume_checkpoint(run_dir: Path) -> tuple[Path, dict]:
    """The newest readable checkpoint of a run: the one latest.json names, or,
    if that one is truncated or unreadable, the newest intact one before it (with a warning)."""
    try:
        named = latest_checkpoint(run_dir)
    except CheckpointError as e:
        log.warning("%s", e)
        named = None
    candidates = _checkpoints_newest_first(run_dir)
    if named is not None and named.name == AVERAGED_NAME:
        # the average is a policy, not a training state: a run extended past it continues
        # from its last trained weights (the newest model_<it>.pt), as it would have unaveraged
        named = None
    if named is not None:
        candidates = [named] + [p for p in candidates if p != named]
    if not candidates:
        raise FileNotFoundError(f"nothing to resume in '{run_dir}': no checkpoints")
    problems = []
    for p in candidates:
        try:
            ckpt = load_checkpoint(p)
            checkpoint_meta(ckpt)
        except (CheckpointError, FileNotFoundError) as e:
            problems.append(str(e))
            continue
        if problems:
            msg = f"resuming from '{p}' instead: " + "; ".join(problems)
            log.warning("%s", msg)
            print(f"skatesim train: warning: {msg}", file=sys.stderr)
        return p, ckpt
    raise CheckpointError(f"no readable checkpoint in '{run_dir}': " + "; ".join(problems))


# -- config.yaml ----------------------------------------------------------------
def write_config(cfg: TrainConfig, path: Path) -> None:
    """Dump the TrainConfig as YAML (plain types), atomically."""
    atomic_write_bytes(path, yaml.safe_dump(_to_yaml(cfg.to_dict()), sort_keys=False).encode())


def _to_yaml(x):
    if isinstance(x, dict):
        return {k: _to_yaml(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_yaml(v) for v in x]
    return plain(x)


_SECTIONS = {"env": EnvConfig, "ppo": PPOConfig}
# settings added after runs were already being written, with the value every run written
# before them had: their absence is no silent default but what such a run did
ADDED_LATER = {"average_from": None, "torch_threads": None}


def read_config(path) -> TrainConfig:
    """Read a config.yaml written by :func:`write_config`. Every setting must be
    there and known: a missing one would silently become today's default."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({' '.join(str(e).split())})") from None
    if data is None:
        raise ConfigError(f"{path}: is empty (expected the TrainConfig a run writes)")
    _check_keys(path, data, TrainConfig, "")
    try:
        return TrainConfig.from_dict(data)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: {e}") from None


def _check_keys(path: Path, data, cls, prefix: str) -> None:
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: '{prefix.rstrip('.') or 'the file'}' must be a mapping of settings, "
                          f"got {type(data).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    for k in data:
        if k not in names:
            raise ConfigError(f"{path}: unknown key '{prefix}{k}' (known: {', '.join(names)})")
    for k in names:
        if k not in data and f"{prefix}{k}" in ADDED_LATER:
            data[k] = ADDED_LATER[f"{prefix}{k}"]
        elif k not in data:
            raise ConfigError(f"{path}: missing key '{prefix}{k}'")
        if k in _SECTIONS and cls is TrainConfig:
            _check_keys(path, data[k], _SECTIONS[k], f"{k}.")


# -- progress.csv --------------------------------------------------------------
def _read_csv_rows(path: Path) -> list[dict]:
    """Complete rows only: a line a kill cut short (no newline, or fields missing) is dropped."""
    if not path.is_file():
        return []
    lines = path.read_text().split("\n")
    complete = lines[:-1]  # the text after the last newline is a partial row (or empty)
    rows = []
    for r in csv.DictReader(complete):
        if None in r or any(r.get(f) is None for f in CSV_FIELDS):
            continue
        try:
            int(r["iteration"])
        except ValueError:
            continue
        rows.append(r)
    return rows


def _truncate_csv(path: Path, last_iteration: int) -> None:
    rows = [r for r in _read_csv_rows(path) if int(r["iteration"]) <= last_iteration]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def policy_device(env_cfg) -> str:
    """Where PPO runs: the Warp backend's CUDA device when it has one, else the CPU."""
    dev = env_cfg.device or ""
    return dev if env_cfg.backend == "warp" and dev.startswith("cuda") else "cpu"


def _last_row(csv_path: Path) -> dict:
    rows = _read_csv_rows(csv_path)
    if not rows:
        return {}

    def num(v):
        try:
            return int(v) if v.lstrip("-").isdigit() else float(v)
        except ValueError:
            return v
    return {k: num(v) for k, v in rows[-1].items()}


def _fmt_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


# -- plain-data state (weights_only checkpoints) --------------------------------
def to_plain_state(x):
    """numpy arrays as tensors and numpy scalars as numbers, recursively: what
    ``torch.load(weights_only=True)`` accepts."""
    if isinstance(x, np.ndarray):
        return torch.from_numpy(x.copy())
    if isinstance(x, dict):
        return {k: to_plain_state(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(to_plain_state(v) for v in x)
    return plain(x)


def from_plain_state(x):
    """The inverse of :func:`to_plain_state` (tensors back to numpy arrays)."""
    if isinstance(x, torch.Tensor):
        return x.numpy()
    if isinstance(x, dict):
        return {k: from_plain_state(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(from_plain_state(v) for v in x)
    return x


def rng_streams_state() -> dict:
    """Python's, numpy's global and torch's random streams, as plain data."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    return {"python": random.getstate(), "numpy": [kind, keys.tolist(), pos, has_gauss, gauss],
            "torch": torch.get_rng_state()}


def restore_rng_streams(state: dict) -> None:
    """Put back what :func:`rng_streams_state` saved."""
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, np.array(keys, dtype=np.uint32), pos, has_gauss, gauss))
    torch.set_rng_state(state["torch"])


# -- rsl_rl extensions -----------------------------------------------------------
class SkateLogger(Logger):
    """rsl_rl's Logger with skatesim's output: per iteration a progress.csv row,
    one progress line and the TensorBoard scalars, no console block; no git diff
    of the library's own install (the run's config.yaml records what made it)."""

    def __init__(self, runner: "SkateRunner", log_dir: str | None, quiet: bool, label: str):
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
        goal_task = cfg.env.task == "skate-to-goal"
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
        self._scalars(it, loss_dict, learning_rate, action_std, rate, mean)
        if not self.quiet:
            eta = (total_it - it - 1) * elapsed / max(it + 1 - self.session_first_it, 1)
            succ = f" | success {row['success_rate']:.2f}" if goal_task else ""
            print(f"[{self.label}] it {it + 1}/{total_it} | steps {row['env_steps']:,} | "
                  f"{rate:,.0f} steps/s | return {row['mean_return']:.2f} | len {row['mean_length']:.0f}{succ} | "
                  f"ETA {_fmt_eta(eta)}", flush=True)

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


def build_ppo(runner: OnPolicyRunner, obs):
    """The PPO algorithm, actor and critic of ``runner.cfg``, built from rsl_rl's
    public classes in the order OnPolicyRunner builds them (the same initial
    weights for a seed), without printing the model summaries."""
    cfg, env, device = runner.cfg, runner.env, runner.device
    alg_class, alg_cfg = resolve_class(cfg["algorithm"])
    actor_class, actor_cfg = resolve_class(cfg["actor"])
    critic_class, critic_cfg = resolve_class(cfg["critic"])
    actor = actor_class(obs, cfg["obs_groups"], "actor", env.num_actions, **actor_cfg).to(device)
    critic = critic_class(obs, cfg["obs_groups"], "critic", 1, **critic_cfg).to(device)
    storage = RolloutStorage("rl", env.num_envs, cfg["num_steps_per_env"], obs, [env.num_actions], device)
    return alg_class(actor, critic, storage, device=device, **alg_cfg, multi_gpu_cfg=cfg["multi_gpu"])


class SkateRunner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are atomic, plain data, carry skatesim
    metadata and the resume state, and land in the run's checkpoints/ folder.

    OnPolicyRunner's constructor prints the model summaries to stdout; this one
    builds the same objects (:func:`build_ppo`) quietly and installs
    :class:`SkateLogger` as the runner's logger.
    """

    def __init__(self, env: SkateVecEnv, cfg: TrainConfig, run_dir: Path | None, quiet: bool = False,
                 label: str | None = None):
        self.env, self.cfg, self.device = env, cfg.rsl_rl_dict(), "cpu"
        self.skate_cfg = cfg
        self.run_dir = run_dir
        self.extra_state = {"env_steps": 0, "wall_clock_s": 0.0}
        self._configure_multi_gpu()
        self.alg = build_ppo(self, env.get_observations())
        log_dir = str(run_dir / "tb") if run_dir is not None else None
        self.logger = SkateLogger(self, log_dir, quiet, label or f"{cfg.env.system} {cfg.env.task}")
        self.current_learning_iteration = 0

    def set_scheduled_learning_rate(self, iteration: int) -> None:
        """Give update ``iteration`` (0-based) its rate under a schedule skatesim runs
        (``PPOConfig.learning_rate_at``); a no-op for rsl_rl's own schedules."""
        rate = self.skate_cfg.ppo.learning_rate_at(iteration, self.skate_cfg.iterations)
        if rate is None:
            return
        self.alg.learning_rate = rate
        for group in self.alg.optimizer.param_groups:
            group["lr"] = rate

    def meta(self) -> dict:
        """The checkpoint's skatesim metadata (plain types)."""
        e = self.skate_cfg.env
        return to_plain_state({"system": e.system, "task": e.task, "num_obs": self.env.num_obs,
                               "num_actions": self.env.num_actions, "iteration": self.current_learning_iteration,
                               **self.extra_state, "config": self.skate_cfg.to_dict()})

    def resume_state(self) -> dict:
        """Everything a later iteration depends on besides the networks and optimiser."""
        return {"rng": rng_streams_state(), "env": to_plain_state(self.env.get_state()),
                "episodes": self.logger.get_state()}

    def load_networks(self, ckpt: dict, everything: bool = False) -> None:
        """Load the actor and critic (with their normalisers) from a checkpoint;
        ``everything`` adds the optimiser. A mismatch is a CheckpointError."""
        what = None if everything else {"actor": True, "critic": True, "optimizer": False, "iteration": False}
        try:
            self.alg.load(ckpt, what, True)
        except (RuntimeError, KeyError, ValueError) as e:
            raise CheckpointError(f"checkpoint does not fit the networks of {self.skate_cfg.env.system} "
                                  f"{self.skate_cfg.env.task}: {' '.join(str(e).split())[:300]}") from None

    def restore(self, ckpt: dict) -> None:
        """Continue from a checkpoint of this run: networks, optimiser, counters and resume state."""
        self.load_networks(ckpt, everything=True)
        meta = checkpoint_meta(ckpt)
        self.current_learning_iteration = int(ckpt["iter"]) + 1
        self.extra_state = {"env_steps": int(meta["env_steps"]), "wall_clock_s": float(meta["wall_clock_s"])}
        state = ckpt.get("resume")
        if state is None:  # a checkpoint from before exact resume: networks and counters only
            log.warning("checkpoint has no resume state: environments and random streams restart")
            return
        self.env.set_state(from_plain_state(state["env"]))
        self.logger.set_state(state["episodes"])
        restore_rng_streams(state["rng"])

    def save(self, path: str, infos: dict | None = None) -> None:
        """Write checkpoints/model_<it>.pt atomically, then point latest.json at it."""
        if self.run_dir is None:
            return
        it = self.current_learning_iteration
        ckdir = self.run_dir / "checkpoints"
        ckdir.mkdir(parents=True, exist_ok=True)
        target = ckdir / f"model_{it}.pt"
        state = self.alg.save()
        state["iter"] = it
        state["infos"] = {**(infos or {}), "skatesim": self.meta()}
        state["resume"] = self.resume_state()
        atomic_torch_save(state, target)
        atomic_write_bytes(ckdir / "latest.json", json.dumps({"checkpoint": target.name, "iteration": it}).encode())


def averaged_checkpoint(run_dir: Path, average_from: float, save_interval: int | None = None) -> dict:
    """A checkpoint whose actor and critic are the mean of the run's checkpoints saved from
    ``average_from`` of the way to its newest one on, every ``save_interval`` iterations (default:
    the interval the run saved at, from its newest checkpoint's config; train/averaging.py).
    The run is untouched."""
    run_dir = Path(run_dir)
    newest = next((p for p in _checkpoints_newest_first(run_dir) if _saved_iteration(p) >= 0), None)
    if newest is None:
        raise FileNotFoundError(f"run '{run_dir}' has no checkpoints to average (no checkpoints/model_<it>.pt)")
    last_ckpt = load_checkpoint(newest)
    if save_interval is None:
        save_interval = int(checkpoint_meta(last_ckpt)["config"]["save_interval"])
    its = averaged_iterations(_saved_iteration(newest), save_interval, average_from)
    missing = missing_checkpoints(run_dir, its)
    if missing:
        raise CheckpointError(f"cannot average run '{run_dir}' (average_from = {average_from}): it lacks "
                              f"{', '.join(p.name for p in missing)}, saved when it trained")
    # only the networks of all but the last: a checkpoint's resume state is most of its size
    kept = [{k: load_checkpoint(checkpoint_file(run_dir, i))[k] for k in NETWORKS} for i in its[:-1]]
    final = average_networks(kept + [last_ckpt])
    final["infos"] = {**final["infos"], "skatesim": {**final["infos"]["skatesim"], "averaged_iterations": its}}
    return final


def write_averaged_policy(run_dir: Path, cfg: TrainConfig, quiet: bool = False) -> Path:
    """Average the finished run's checkpoints from ``cfg.average_from`` on into
    ``checkpoints/averaged.pt`` and point latest.json at it."""
    final = averaged_checkpoint(run_dir, cfg.average_from, cfg.save_interval)
    its = final["infos"]["skatesim"]["averaged_iterations"]
    ckdir = run_dir / "checkpoints"
    atomic_torch_save(final, ckdir / AVERAGED_NAME)
    atomic_write_bytes(ckdir / "latest.json", json.dumps({"checkpoint": AVERAGED_NAME, "iteration": its[-1],
                                                          "averaged_iterations": its}).encode())
    if not quiet:
        print(f"[train] final policy: the mean of {len(its)} checkpoints (iterations {its[0]}..{its[-1]}, every "
              f"{cfg.save_interval}) in {ckdir / AVERAGED_NAME}", file=sys.stderr)
    return ckdir / AVERAGED_NAME


# -- train -------------------------------------------------------------------------
@contextmanager
def torch_threads(n: int | None):
    """Run the block on ``n`` torch threads (None: as they are), then restore the count."""
    before = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def train(cfg: TrainConfig | None, run_dir, resume: bool = False, quiet: bool = False,
          label: str | None = None, lock_wait_s: float = 0.0) -> dict:
    """Train (or resume) a run; returns a summary dict of the final iteration.
    ``label`` names the run in progress lines (default: system and task). The run
    directory is held by this process until it returns (another holder: wait
    up to ``lock_wait_s``, then :class:`~skatesim.train.rundir.RunDirLocked`)."""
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
        if _checkpoints_newest_first(run_dir) or (run_dir / "checkpoints" / "latest.json").is_file():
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
            _truncate_csv(csv_path, int(loaded["iter"]))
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
    last = runner.logger.last_row or _last_row(csv_path)  # a finished run resumed: its last row
    return {"run_dir": str(run_dir), "iterations": cfg.iterations, **last}
