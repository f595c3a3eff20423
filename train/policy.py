"""Load a trained policy from a skatesim checkpoint, for evaluation, export and play."""
from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.config import TrainConfig
from skatesim.train.runner import SkateRunner, check_compatible, checkpoint_meta, load_checkpoint


@dataclass
class LoadedPolicy:
    config: TrainConfig
    meta: dict
    runner: SkateRunner
    model: torch.nn.Module

    def act(self, obs: np.ndarray, stochastic: bool = False) -> np.ndarray:
        td = TensorDict({"policy": torch.from_numpy(np.asarray(obs, dtype=np.float32))},
                        batch_size=[len(obs)])
        with torch.inference_mode():
            a = self.model(td, stochastic_output=stochastic)
        return a.numpy()


def load_policy(checkpoint, env: SkateVecEnv | None = None, **env_overrides) -> tuple[LoadedPolicy, SkateVecEnv]:
    """Rebuild the run's networks on an environment (a new one from the run's
    config, with ``env_overrides``, unless one is given) and load the weights."""
    ckpt = load_checkpoint(checkpoint)
    meta = checkpoint_meta(ckpt)
    cfg = TrainConfig.from_dict(meta["config"])
    if env is None:
        env = SkateVecEnv(cfg.env.replace(**env_overrides))
    check_compatible(meta, env.num_obs, env.num_actions)
    # the random initial weights are overwritten below: drawing them must not move
    # the caller's torch random stream
    with contextlib.redirect_stdout(io.StringIO()), torch.random.fork_rng(devices=[]):
        runner = SkateRunner(env, cfg, None)
    runner.alg.load(ckpt, {"actor": True, "critic": True, "optimizer": False, "iteration": False}, True)
    model = runner.get_inference_policy()
    return LoadedPolicy(cfg, meta, runner, model), env


def checkpoint_path(path) -> Path:
    """A checkpoint file, a run directory (its latest checkpoint) or ``pretrained:NAME``."""
    from skatesim import pretrained
    from skatesim.train.runner import latest_checkpoint

    if pretrained.is_spec(path):
        return Path(pretrained.PREFIX + pretrained.folder(str(path)).name)
    p = Path(path)
    if p.is_dir():
        latest = latest_checkpoint(p)
        if latest is None:
            raise FileNotFoundError(f"run directory '{p}' has no checkpoints")
        return latest
    return p
