"""One skating environment through the Gymnasium API.

Like Gymnasium's ``Ant-v5``, behaviour is set by constructor arguments with
documented defaults (any :class:`~skatesim.envs.config.EnvConfig` field), the
standard ``reset(seed=...)`` / ``step`` contract holds, and the episode's
1000-step limit is reported as truncation. Actions are ``MultiDiscrete([3] *
A)``: index 0, 1, 2 mean -eps, 0, +eps on each reference.

Made from an id (``gym.make("skatesim/SkateStraight-SS-v0", ...)``), the env refuses
kwargs that contradict the id (``task``, ``system``) and kwargs it would ignore
(``num_envs`` other than 1: use ``gym.make_vec``), each with a one-line ValueError.
After :meth:`SkateEnv.close`, ``reset``, ``step``, ``render`` and pickling raise
``gymnasium.error.ClosedEnvironmentError``.

Pickling, as Gymnasium's MuJoCo envs allow: ``pickle.dumps(env)`` keeps the config
and the state (:meth:`SkateBatchEnv.get_state`, the live IK modes' warm starts and
memo, the Gymnasium random streams, on PyBullet each client's ``saveBullet`` world),
never the simulator; unpickling builds a new simulator from the config and puts the
state back, so the copy continues bit for bit as the original would, on MuJoCo and
PyBullet alike (a vector env on PyBullet worker processes, ``num_workers`` > 1, carries
no world files: its copy agrees up to the contact solver's warm start).
"""
from __future__ import annotations

from dataclasses import fields

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError

from skatesim import validation as v
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.envs.registration import resolve_id_kwargs

CONFIG_FIELDS = frozenset(f.name for f in fields(EnvConfig))


def gym_to_ternary(action, shape: tuple[int, ...]) -> np.ndarray:
    """Gymnasium's MultiDiscrete(3) indices {0, 1, 2} as the core's {-1, 0, +1}."""
    a = np.asarray(action)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if not np.all(np.isin(a, (0, 1, 2))):
        raise ValueError(f"action entries must be in {{0, 1, 2}} (MultiDiscrete 3), got {np.unique(a).tolist()}")
    return a.astype(np.int64) - 1


def env_settings(where: str, env_id: str | None, task: str | None, system: str | None,
                 config: dict) -> tuple[str, str]:
    """The ``(task, system)`` a Gymnasium env builds (from its id where not given), after
    refusing what it would otherwise build wrongly or drop silently: a ``task``/``system``
    contradicting ``env_id``, and a kwarg that is no EnvConfig field (one-line ValueError
    naming ``where`` and the kwarg)."""
    task, system = resolve_id_kwargs(env_id, task, system)
    for name, value in config.items():
        if name not in CONFIG_FIELDS:
            v.fail(where, name, value, "is not a setting of this env (see EnvConfig's fields)",
                   kind="kwarg")
    return task, system


def core_snapshot(core: SkateBatchEnv) -> dict:
    """What a rebuilt core needs to continue exactly where ``core`` is: its
    :meth:`~SkateBatchEnv.get_state`, the per-env random streams (the vector env's) and a
    live IK mode (``ik_mode`` 'function' or 'cache'), whose warm starts and memo steer later
    solves, and on PyBullet each client's world file (its contact warm start). The table IK
    is rebuilt from its disk cache instead (it is the same table)."""
    ik = getattr(core.actions, "ik", None)
    # PyBullet's own world file adds the contact solver's warm start (MuJoCo's state is complete)
    engine = getattr(core.sim, "engine_snapshot", None)
    return {"core": core.get_state(), "engine": None if engine is None else engine(),
            "env_rngs": None if core.env_rngs is None else [g.bit_generator.state for g in core.env_rngs],
            "ik": ik if ik is not None and ik.mode != "table" else None}


def core_from_snapshot(cfg: EnvConfig, snapshot: dict) -> SkateBatchEnv:
    """A new core (and simulator) built from ``cfg``, holding the state of :func:`core_snapshot`."""
    core = SkateBatchEnv(cfg, auto_reset=False)
    core.set_state(snapshot["core"])
    if snapshot["engine"] is not None:
        core.sim.restore_engine_snapshot(snapshot["engine"])
    if snapshot["env_rngs"] is not None:
        core.env_rngs = [np.random.default_rng() for _ in snapshot["env_rngs"]]
        for g, state in zip(core.env_rngs, snapshot["env_rngs"]):
            g.bit_generator.state = state
    if snapshot["ik"] is not None:
        core.actions.ik = snapshot["ik"]
    return core


class PicklesCore:
    """Pickling for an env that holds a :class:`SkateBatchEnv` as ``core`` and its config as
    ``cfg``: everything but ``_not_pickled`` plus :func:`core_snapshot`; unpickling rebuilds the
    simulator from the config and puts the state back (the unpickled attributes are None)."""
    _not_pickled: tuple[str, ...] = ("core",)

    def __getstate__(self) -> dict:
        self._check_open("pickling")
        state = {k: val for k, val in self.__dict__.items() if k not in self._not_pickled}
        state["_snapshot"] = core_snapshot(self.core)
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        snapshot = state.pop("_snapshot")
        self.__dict__.update(state, **{k: None for k in self._not_pickled})
        self.core = core_from_snapshot(self.cfg, snapshot)


class SkateEnv(PicklesCore, gym.Env):
    """One skating environment with Gymnasium's Env API and MultiDiscrete(3) actions.

    Picklable: a copy rebuilds its simulator and continues as the original (see the
    module's docstring). Once closed, every call but ``close`` raises
    ``ClosedEnvironmentError``."""
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str | None = None, system: str | None = None, backend: str = "mujoco",
                 render_mode: str | None = None, width: int = 480, height: int = 360,
                 env_id: str | None = None, **config):
        """
        Args:
            task: "skate-straight" or "skate-to-goal" (None: the id's, else skate-straight).
            system: "ss", "fs-cs" or "fs-js" (None: the id's, else ss).
            backend: "mujoco" (default) or "pybullet".
            render_mode: None or "rgb_array" (MuJoCo offscreen, whatever the backend).
            env_id: the Gymnasium id the env is made under (``gym.make`` passes it from the
                registration); ``task`` and ``system`` must agree with it.
            **config: any other EnvConfig field (ik_mode, friction_range, ...). ``num_envs``
                can only be 1 (``gym.make_vec(id, num_envs=N)`` makes N); ``num_workers`` is
                accepted and has no effect on one env, so that one set of kwargs serves
                ``make_vec``'s ``sync`` and ``vector_entry_point`` modes alike.

        Raises:
            ValueError: a kwarg contradicting ``env_id``, one that is no setting, ``num_envs``
                other than 1, or a bad value (one line naming it).
        """
        where = env_id or "SkateEnv"
        if render_mode not in (None, "rgb_array"):
            v.fail(where, "render_mode", render_mode, "must be None or 'rgb_array'", kind="kwarg")
        task, system = env_settings(where, env_id, task, system, config)
        if config.get("num_envs", 1) != 1:
            v.fail(where, "num_envs", config["num_envs"], "is not used by a single env; "
                   f"gymnasium.make_vec({env_id or 'ID'!r}, num_envs=N) makes N", kind="kwarg")
        config.pop("num_envs", None)
        self.cfg = EnvConfig.for_task(task, system=system, backend=backend, num_envs=1, **config)
        self.core = SkateBatchEnv(self.cfg, auto_reset=False)
        self.render_mode = render_mode
        self._size = (width, height)
        self._renderer = None
        self._closed = False
        n = self.core.num_obs
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete([3] * self.core.num_actions)
        self.observation_names = self.core.layout.names

    def _check_open(self, call: str) -> None:
        """ClosedEnvironmentError naming ``call`` once :meth:`close` has run."""
        if self._closed:
            raise ClosedEnvironmentError(f"SkateEnv: {call} after close(); make a new env")

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a new episode; returns (observation, info). ``seed`` reseeds the
        episode randomisation (friction, terrain shift, initial noise) too."""
        self._check_open("reset()")
        super().reset(seed=seed)
        if seed is not None:
            self.core.rng = np.random.default_rng(seed)
        self.core.reset_envs(np.array([0]))
        return self.core.observe()[0], {}

    def step(self, action):
        """One control step; returns (obs, reward, terminated, truncated, info) with
        info's ``success``, ``fell`` and ``diverged`` flags."""
        self._check_open("step()")
        a = gym_to_ternary(action, (self.core.num_actions,))
        obs, reward, terminated, truncated, info = self.core.step(a[None])
        info_out = {"success": bool(info["success"][0]), "fell": bool(info["fell"][0]),
                    "diverged": bool(info["diverged"][0])}
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info_out

    def render(self):
        """The current frame as an RGB array (None unless render_mode is 'rgb_array')."""
        self._check_open("render()")
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            # mujoco only once a frame is asked for: importing or stepping the env loads no simulator
            from skatesim.backends.mujoco_render import SceneRenderer

            self._renderer = SceneRenderer(self.core.scene, *self._size)
        s = self.core.state
        return self._renderer.render(s.subset([0]), shift=self.core.sim.shift[0],
                                     amplitude_scale=self.core.sim.amplitude_scale[0])

    def close(self):
        """Release the renderer and the backend; a second close does nothing."""
        if self._closed:
            return
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.core.close()

    _not_pickled = ("core", "_renderer")  # the simulator and the renderer are rebuilt on unpickling
