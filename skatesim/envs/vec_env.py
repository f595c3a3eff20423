"""The rsl_rl VecEnv over a batch of skating environments.

Its core keeps its arrays where the backend's state is (``arrays.default_arrays``):
numpy for MuJoCo and PyBullet, whose tensors are made on the host without a copy;
torch on the Warp device for ``warp``, whose observations, rewards and dones are
handed to PPO where they are, with no host round trip.
"""
from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from skatesim.arrays import default_arrays
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig


class SkateVecEnv(VecEnv):
    """rsl_rl's two-method interface; finished environments reset inside ``step``.

    ``extras["time_outs"]`` marks truncations (PPO bootstraps them); finished
    episodes' statistics go to ``extras["log"]`` and to ``completed``, a list the
    trainer drains for its CSV.
    """

    def __init__(self, cfg: EnvConfig, device: str = "cpu", terrain=None, arrays: str | None = None):
        # arrays: the core's namespace ("numpy" or "torch"; None: chosen from the backend)
        self.core = SkateBatchEnv(cfg, terrain=terrain, arrays=arrays or default_arrays(cfg))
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
        return self._tensor(self.core.episode_length)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        """Set the episode step counters (rsl_rl randomises them at the start)."""
        if self.core.xp.is_numpy:
            self.core.episode_length[:] = np.asarray(value.cpu(), dtype=np.int64)
        else:
            self.core.episode_length[:] = value.to(self.core.episode_length.device, torch.int64)

    def _tensor(self, x, dtype=None) -> torch.Tensor:
        """A core array as a tensor on the policy's device: numpy shared without a copy,
        a tensor already there as it is."""
        t = torch.from_numpy(x) if isinstance(x, np.ndarray) else x
        return t.to(device=self.device, dtype=dtype or t.dtype)

    def _td(self, obs) -> TensorDict:
        return TensorDict({"policy": self._tensor(obs)}, batch_size=[self.num_envs], device=self.device)

    def get_observations(self) -> TensorDict:
        """The latest observations as rsl_rl's TensorDict (group 'policy')."""
        return self._td(self._obs)

    def step(self, actions: torch.Tensor):
        """One control step; returns (obs, rewards, dones, extras) as rsl_rl expects."""
        if self.core is None:
            raise RuntimeError("SkateVecEnv.step after close(): make a new environment")
        xp = self.core.xp
        if xp.is_numpy:
            a = actions.detach().cpu().numpy() if isinstance(actions, torch.Tensor) else np.asarray(actions)
        else:  # the core checks and uses them on its device
            a = actions.detach() if isinstance(actions, torch.Tensor) else torch.as_tensor(np.asarray(actions))
        obs, reward, terminated, truncated, info = self.core.step(a)
        self._obs = obs
        dones = terminated | truncated
        extras = {"time_outs": self._tensor(truncated, torch.float32)}
        log = {"diverged_resets": float(self.core.divergence_count)}
        ep = info.get("episodes")
        if ep is not None:
            ep = {k: xp.host(v) for k, v in ep.items()}  # the trainer's CSV statistics are host numbers
            self.completed.append(ep)
            if self.core.task.has_success:  # a task without success gets no always-0 curve
                log["episode_success"] = float(np.mean(ep["success"]))
            log["episode_fell"] = float(np.mean(ep["fell"]))
        extras["log"] = log
        return (self._td(obs), self._tensor(reward, torch.float32), self._tensor(dones, torch.float32), extras)

    def close(self) -> None:
        """Release the environments; later steps raise."""
        if self.core is not None:
            self.core.close()
            self.core = None

    def get_state(self) -> dict:
        """The environments' state and the last observation (exact resume)."""
        return {"core": self.core.get_state(), "obs": np.array(self.core.xp.host(self._obs))}

    def set_state(self, saved: dict) -> None:
        """Put back what :meth:`get_state` returned."""
        self.core.set_state(saved["core"])
        self._obs = self.core.xp.asarray(np.array(saved["obs"], dtype=np.float32))
