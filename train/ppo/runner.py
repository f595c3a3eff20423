"""rsl_rl's OnPolicyRunner for the skating envs: the same PPO, actor, critic and storage
built quietly, checkpoints that are atomic, plain data and carry skatesim metadata and the
resume state (bit for bit on MuJoCo; see the docs' "What is safe").

rsl_rl is extended, never patched: :class:`SkateRunner` subclasses OnPolicyRunner and
installs :class:`~skatesim.train.ppo.logger.SkateLogger`.
"""
from __future__ import annotations

import json
import logging
from contextlib import contextmanager
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.storage import RolloutStorage
from rsl_rl.utils.utils import resolve_class

from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.ppo.logger import SkateLogger
from skatesim.train.runs.checkpoints import CheckpointError, checkpoint_meta
from skatesim.train.runs.meta import CheckpointMeta
from skatesim.train.runs.rng import from_plain_state, restore_rng_streams, rng_streams_state, to_plain_state
from skatesim.train.runs.rundir import atomic_torch_save, atomic_write_bytes

log = logging.getLogger("skatesim.train")


def policy_device(env_cfg) -> str:
    """Where PPO runs: the Warp backend's CUDA device when it has one, else the CPU."""
    dev = env_cfg.device or ""
    return dev if env_cfg.engine.arrays == "torch" and dev.startswith("cuda") else "cpu"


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

    def meta(self) -> CheckpointMeta:
        """The checkpoint's skatesim metadata (its config as plain types)."""
        e = self.skate_cfg.env
        return CheckpointMeta(system=e.system, task=e.task, num_obs=int(self.env.num_obs),
                              num_actions=int(self.env.num_actions), iteration=self.current_learning_iteration,
                              env_steps=int(self.extra_state["env_steps"]),
                              wall_clock_s=float(self.extra_state["wall_clock_s"]),
                              config=to_plain_state(self.skate_cfg.to_dict()))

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
        self.extra_state = {"env_steps": meta.env_steps, "wall_clock_s": meta.wall_clock_s}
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
        state["infos"] = {**(infos or {}), "skatesim": self.meta().to_dict()}
        state["resume"] = self.resume_state()
        atomic_torch_save(state, target)
        atomic_write_bytes(ckdir / "latest.json", json.dumps({"checkpoint": target.name, "iteration": it}).encode())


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
