"""Load a trained policy from a skatesim checkpoint, for evaluation, export and play."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict

from skatesim import pretrained
from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.ppo.runner import SkateRunner
from skatesim.train.runs.checkpoints import CheckpointError, check_compatible, checkpoint_meta, checkpoint_path, load_checkpoint
from skatesim.train.runs.meta import CheckpointMeta


@dataclass
class LoadedPolicy:
    """A checkpoint's policy with its config and metadata, ready to act."""
    config: TrainConfig
    meta: CheckpointMeta
    runner: SkateRunner
    model: torch.nn.Module

    def act(self, obs: np.ndarray, stochastic: bool = False) -> np.ndarray:
        """Actions for a batch of observations: the most likely, or sampled if ``stochastic``."""
        td = TensorDict({"policy": torch.from_numpy(np.asarray(obs, dtype=np.float32))},
                        batch_size=[len(obs)])
        with torch.inference_mode():
            a = self.model(td, stochastic_output=stochastic)
        return a.numpy()


def load_policy(checkpoint, env: SkateVecEnv | None = None, **env_overrides) -> tuple[LoadedPolicy, SkateVecEnv]:
    """Rebuild the run's networks on an environment (a new one from the run's
    config, with ``env_overrides``, unless one is given) and load the weights."""
    ckpt = load_checkpoint(checkpoint_path(checkpoint))
    meta = checkpoint_meta(ckpt)
    cfg = TrainConfig.from_dict(meta.config)
    if env is None:
        # numpy core: evaluation, video and the viewer drive it with host controllers
        env = SkateVecEnv(cfg.env.replace(**env_overrides), arrays="numpy")
    check_compatible(meta, env.num_obs, env.num_actions)
    # the random initial weights are overwritten below: drawing them must not move
    # the caller's torch random stream
    with torch.random.fork_rng(devices=[]):
        runner = SkateRunner(env, cfg, None)
    try:
        runner.load_networks(ckpt)
    except CheckpointError as e:
        raise CheckpointError(f"checkpoint '{checkpoint}': {e}") from None
    model = runner.get_inference_policy()
    return LoadedPolicy(cfg, meta, runner, model), env


def load_pretrained(name: str, **env_overrides) -> tuple[LoadedPolicy, SkateVecEnv]:
    """``(policy, env)``: shipped policy ``name`` (see ``skatesim pretrained list``) on a new
    environment of its training config, with ``env_overrides`` (e.g. ``backend="pybullet"``)."""
    return load_policy(pretrained.PREFIX + pretrained.folder(name).name, **env_overrides)
