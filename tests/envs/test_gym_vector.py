"""Gymnasium conventions: ids registered on import, and the batched vector env
(`make_vec(..., vectorization_mode="vector_entry_point")`) against SyncVectorEnv."""
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, VectorEnv

import skatesim

gym.register_envs(skatesim)


def test_import_registers_ids_and_stays_light():
    code = ("import sys, gymnasium as gym, skatesim\n"
            "heavy = [m for m in ('torch', 'mujoco', 'pybullet', 'rsl_rl') if m in sys.modules]\n"
            "assert not heavy, heavy\n"
            "env = gym.make('skatesim/SkateStraight-SS-v0')\n"
            "assert env.spec.max_episode_steps == 1000, env.spec.max_episode_steps\n"
            "env.reset(seed=0); env.step(env.action_space.sample()); env.close()\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]


def _run_both(env_id, n, steps, seed=3, **kwargs):
    """Step the batched vector env and SyncVectorEnv of n single envs with the same
    seeds and actions; return the two lists of (obs, reward, term, trunc, info)."""
    fast = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kwargs)
    assert isinstance(fast, VectorEnv) and fast.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert fast.single_observation_space == sync.single_observation_space
    assert fast.single_action_space == sync.single_action_space
    assert fast.observation_space == sync.observation_space and fast.action_space == sync.action_space
    out = {"fast": [], "sync": []}
    for name, env in (("fast", fast), ("sync", sync)):
        out[name].append(env.reset(seed=seed))
        rng = np.random.default_rng(0)
        for _ in range(steps):
            out[name].append(env.step(rng.integers(0, 3, size=env.action_space.shape)))
        env.close()
    return out["fast"], out["sync"]


@pytest.mark.parametrize("env_id, kwargs", [
    ("skatesim/SkateStraight-SS-v0", {"episode_length": 25}),
    ("skatesim/SkateToGoal-SS-v0", {"max_episode_steps": 20}),
    ("skatesim/SkateToGoal-FSJS-v0", {"episode_length": 15}),
    # success at once: every step is a termination followed by an autoreset
    ("skatesim/SkateToGoal-SS-v0", {"goal": (0.1, 0.0), "episode_length": 50}),
])
def test_vector_entry_point_equals_sync_vector_env(env_id, kwargs):
    fast, sync = _run_both(env_id, n=3, steps=60, **kwargs)
    ended = 0
    for t, (a, b) in enumerate(zip(fast, sync)):
        assert data_equivalence(a, b, exact=True), f"step {t} differs"
        if len(a) == 5:
            ended += int((a[2] | a[3]).sum())
    assert ended >= 3  # the comparison went through autoresets


def test_vector_entry_point_pybullet_workers_equal_sync():
    kwargs = {"backend": "pybullet", "episode_length": 12}
    fast, sync = _run_both("skatesim/SkateStraight-SS-v0", n=4, steps=30, num_workers=2, **kwargs)
    for t, (a, b) in enumerate(zip(fast, sync)):
        assert data_equivalence(a, b, exact=True), f"step {t} differs"


def test_vector_env_rejects_bad_actions_and_seeds():
    env = gym.make_vec("skatesim/SkateStraight-SS-v0", num_envs=2, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 8\)"):
        env.step(np.ones((3, 8), dtype=int))
    with pytest.raises(ValueError, match="MultiDiscrete"):
        env.step(np.full((2, 8), 3))
    with pytest.raises(ValueError, match="3 seeds"):
        env.reset(seed=[1, 2, 3])
    env.close()
