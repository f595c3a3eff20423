"""The rsl_rl VecEnv over a batch of skating environments (torch on CPU)."""
from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig


class SkateVecEnv(VecEnv):
    """rsl_rl's two-method interface; finished environments reset inside ``step``.

    ``extras["time_outs"]`` marks truncations (PPO bootstraps them); finished
    episodes' statistics go to ``extras["log"]`` and to ``completed``, a list the
    trainer drains for its CSV.
    """

    def __init__(self, cfg: EnvConfig, device: str = "cpu", terrain=None):
        self.core = SkateBatchEnv(cfg, terrain=terrain)
        self.cfg = cfg
        self.num_envs = cfg.num_envs
        self.num_actions = self.core.num_actions
        self.num_obs = self.core.num_obs
        self.max_episode_length = cfg.episode_length
        self.device = device
        self._obs = self.core.observe()
        self.completed: list[dict] = []

    # rsl_rl may assign a fresh tensor (random initial episode lengths); keep the core in sync
    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Control steps taken so far in each environment's episode, (N,) int64."""
        return torch.from_numpy(self.core.episode_length)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        """Set the episode step counters (rsl_rl randomises them at the start)."""
        self.core.episode_length[:] = np.asarray(value.cpu(), dtype=np.int64)

    def _td(self, obs: np.ndarray) -> TensorDict:
        return TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[self.num_envs], device=self.device)

    def get_observations(self) -> TensorDict:
        """The latest observations as rsl_rl's TensorDict (group 'policy')."""
        return self._td(self._obs)

    def step(self, actions: torch.Tensor):
        """One control step; returns (obs, rewards, dones, extras) as rsl_rl expects."""
        if self.core is None:
            raise RuntimeError("SkateVecEnv.step after close(): make a new environment")
        a = actions.detach().cpu().numpy() if isinstance(actions, torch.Tensor) else np.asarray(actions)
        obs, reward, terminated, truncated, info = self.core.step(a)
        self._obs = obs
        dones = terminated | truncated
        extras = {"time_outs": torch.from_numpy(truncated.astype(np.float32))}
        log = {"diverged_resets": float(self.core.divergence_count)}
        ep = info.get("episodes")
        if ep is not None:
            self.completed.append(ep)
            if self.cfg.task == "skate-to-goal":  # skate-straight has no success: no always-0 curve
                log["episode_success"] = float(np.mean(ep["success"]))
            log["episode_fell"] = float(np.mean(ep["fell"]))
        extras["log"] = log
        return (self._td(obs), torch.from_numpy(reward.astype(np.float32)),
                torch.from_numpy(dones.astype(np.float32)), extras)

    def close(self) -> None:
        """Release the environments; later steps raise."""
        if self.core is not None:
            self.core.close()
            self.core = None

    def get_state(self) -> dict:
        """The environments' state and the last observation (exact resume)."""
        return {"core": self.core.get_state(), "obs": self._obs.copy()}

    def set_state(self, saved: dict) -> None:
        """Put back what :meth:`get_state` returned."""
        self.core.set_state(saved["core"])
        self._obs = np.array(saved["obs"], dtype=np.float32)
