"""N skating environments as one Gymnasium ``VectorEnv``, stepped by the batch core.

``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``
builds this: one :class:`~skatesim.envs.batch.SkateBatchEnv` of N environments,
so MuJoCo steps all N in one ``mujoco.rollout`` call and PyBullet over its
worker processes (``num_workers``), instead of N separate single environments
as ``SyncVectorEnv`` does.

Semantics are those of ``SyncVectorEnv`` over N :class:`~skatesim.envs.gym_env.SkateEnv`
(tested step by step, autoresets included):

- autoreset mode ``NEXT_STEP`` (``metadata["autoreset_mode"]``): the step after
  an env terminated or truncated returns that env's first observation of a new
  episode, reward 0, ``terminated = truncated = False``, and ignores its action;
- ``reset(seed=s)`` seeds env i with ``s + i`` (a list gives one seed per env),
  each env drawing its randomisation from a stream of its own exactly as a lone
  ``SkateEnv`` reset with that seed; before any seed, env i's stream is seeded
  with ``seed + i`` of the config;
- ``infos`` hold ``success``, ``fell``, ``diverged`` with Gymnasium's ``_key``
  masks (false for envs that were autoreset in that step);
- ``step`` before every env has been reset raises ``gymnasium.error.ResetNeeded`` (as
  the ``OrderEnforcing`` single envs of a ``SyncVectorEnv`` do); ``reset`` and ``step``
  after ``close`` raise ``gymnasium.error.ClosedEnvironmentError`` (as ``AsyncVectorEnv``).

Made from an id, it refuses a ``task`` or ``system`` contradicting the id and kwargs
that are no setting, like :class:`~skatesim.envs.gym_env.SkateEnv`. It pickles the way
``SkateEnv`` does: the config and state, the simulator rebuilt on unpickling.
"""
from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.envs.gym_env import PicklesCore, env_settings, gym_to_ternary

INFO_KEYS = ("success", "fell", "diverged")


class SkateVectorEnv(PicklesCore, VectorEnv):
    """``num_envs`` skating environments behind Gymnasium's VectorEnv API.

    ``step`` needs every env reset first (``ResetNeeded``); after ``close`` every call but
    ``close`` raises ``ClosedEnvironmentError``. Picklable: a copy rebuilds its simulator
    and continues as the original, per-env random streams included."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 64, task: str | None = None, system: str | None = None,
                 backend: str = "mujoco", max_episode_steps: int | None = None,
                 env_id: str | None = None, **config):
        """
        Args:
            num_envs: environments stepped together.
            task: "skate-straight" or "skate-to-goal" (None: the id's, else skate-straight).
            system: "ss", "fs-cs" or "fs-js" (None: the id's, else ss).
            backend: "mujoco" (default) or "pybullet" (``num_workers=K`` for K processes).
            max_episode_steps: truncate episodes after this many steps (Gymnasium's
                TimeLimit; the registered ids say 1000); the shorter of it and
                ``episode_length`` applies.
            env_id: the Gymnasium id it is made under (``make_vec`` passes it from the
                registration); ``task`` and ``system`` must agree with it.
            **config: any other EnvConfig field (ik_mode, friction_range, ...).

        Raises:
            ValueError: a kwarg contradicting ``env_id``, one that is no setting, or a bad
                value (one line naming it).
        """
        task, system = env_settings(env_id or "SkateVectorEnv", env_id, task, system, config)
        if max_episode_steps is not None:
            length = config.get("episode_length", EnvConfig.episode_length)
            config["episode_length"] = min(int(length), int(max_episode_steps))
        self.cfg = EnvConfig.for_task(task, system=system, backend=backend, num_envs=num_envs, **config)
        self.core = SkateBatchEnv(self.cfg, auto_reset=False)
        self.num_envs = self.cfg.num_envs
        self.core.env_rngs = [np.random.default_rng(self.cfg.seed + i) for i in range(self.num_envs)]
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(self.core.num_obs,), dtype=np.float32)
        self.single_action_space = spaces.MultiDiscrete([3] * self.core.num_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = self.core.layout.names
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._was_reset = np.zeros(self.num_envs, dtype=bool)  # step needs every env reset once

    def _check_open(self, call: str) -> None:
        """ClosedEnvironmentError naming ``call`` once :meth:`close` has run."""
        if self.closed:
            raise ClosedEnvironmentError(f"SkateVectorEnv: {call} after close(); make a new env")

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Start new episodes in every env (or those of ``options["reset_mask"]``)."""
        self._check_open("reset()")
        n = self.num_envs
        seeds = [None] * n if seed is None else [seed + i for i in range(n)] if isinstance(seed, int) else list(seed)
        if len(seeds) != n:
            raise ValueError(f"reset: {len(seeds)} seeds given for num_envs={n}")
        mask = np.ones(n, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (n,):
                raise ValueError(f"reset: options['reset_mask'] must have shape ({n},), got {mask.shape}")
        if isinstance(seed, int):
            self._np_random, self._np_random_seed = np.random.default_rng(seed), seed
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:
                self.core.env_rngs[i] = np.random.default_rng(seeds[i])
        self.core.reset_envs(np.flatnonzero(mask))
        self._autoreset[mask] = False
        self._was_reset |= mask
        return self.core.observe(), {}

    def step(self, actions):
        """One control step of every env; envs that ended last step start anew instead.
        ResetNeeded while an env has never been reset."""
        self._check_open("step()")
        if not self._was_reset.all():
            never = np.flatnonzero(~self._was_reset).tolist()
            raise ResetNeeded(f"Cannot call step() before reset(): env(s) {never} were never reset")
        a = gym_to_ternary(actions, (self.num_envs, self.core.num_actions))
        obs, reward, terminated, truncated, info = self.core.step(a)
        restart = self._autoreset
        if restart.any():
            self.core.reset_envs(np.flatnonzero(restart))
            obs = self.core.observe()
            reward = np.where(restart, 0.0, reward)
            terminated, truncated = terminated & ~restart, truncated & ~restart
        infos = {}
        if not restart.all():
            for key in INFO_KEYS:
                infos[key] = np.where(restart, False, info[key])
                infos[f"_{key}"] = ~restart
        self._autoreset = terminated | truncated
        return obs, reward.astype(np.float64), terminated, truncated, infos

    def close_extras(self, **kwargs) -> None:
        """Release the backend (worker processes, PyBullet clients)."""
        self.core.close()

