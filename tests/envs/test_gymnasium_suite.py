"""Gymnasium's own environment checks, on every registered skatesim id in both CPU engines.

The project's version of what Gymnasium's repository runs on its own environments
(``tests/envs/test_envs.py`` there, not shipped with the package): ``check_env`` with no
warnings beyond the ones Gymnasium itself expects, the passive checker of ``gym.make``
through a reset and a step, a seeded rollout repeated step for step by a second env, and
an env that survives ``pickle`` and then resets and steps as the original does. Rollouts
are short (the whole file stays within the test-time budget).
"""
import pickle
import re
import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import skatesim
from skatesim.envs.registration import env_ids

gym.register_envs(skatesim)

ENGINES = ("mujoco", "pybullet")
CASES = [(env_id, engine) for env_id in env_ids() for engine in ENGINES]
CASE_IDS = [f"{env_id.split('/')[1]}-{engine}" for env_id, engine in CASES]

# What Gymnasium's checks may say about any env with an unbounded Box observation
# (skatesim's observations are positions and velocities): expected, not failures.
EXPECTED_CHECK_ENV = (
    "A Box observation space minimum value is -infinity. This is probably too low.",
    "A Box observation space maximum value is infinity. This is probably too high.",
)
# the passive checker's note on an id with a newer version (none of skatesim's has one)
EXPECTED_PASSIVE = re.compile(r"The environment (.*?) is out of date\. You should consider upgrading")
ROLLOUT_SEED = 0
ROLLOUT_STEPS = 50


def _unexpected(caught, allowed) -> list[str]:
    """The caught warnings' messages that ``allowed`` (message -> bool) does not accept."""
    return [str(w.message) for w in caught if not allowed(str(w.message))]


@pytest.mark.parametrize("env_id, engine", CASES, ids=CASE_IDS)
def test_check_env_passes_without_unexpected_warnings(env_id, engine):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(env_id, backend=engine).unwrapped
        check_env(env, skip_render_check=True)
        env.close()
    bad = _unexpected(caught, lambda m: any(e in m for e in EXPECTED_CHECK_ENV))
    assert not bad, f"unexpected warnings: {bad}"


@pytest.mark.parametrize("env_id, engine", CASES, ids=CASE_IDS)
def test_passive_env_checker_is_silent_on_reset_and_step(env_id, engine):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(env_id, backend=engine)
        env.reset()
        env.step(env.action_space.sample())
        env.close()
    bad = _unexpected(caught, lambda m: EXPECTED_PASSIVE.search(m) is not None)
    assert not bad, f"unexpected warnings: {bad}"


@pytest.mark.parametrize("env_id, engine", CASES, ids=CASE_IDS)
def test_same_seed_same_rollout(env_id, engine):
    spec = gym.spec(env_id)
    assert spec.nondeterministic is False  # skatesim claims determinism for every id
    env_1 = gym.make(env_id, backend=engine, disable_env_checker=True)
    env_2 = gym.make(env_id, backend=engine, disable_env_checker=True)
    obs_1, info_1 = env_1.reset(seed=ROLLOUT_SEED)
    obs_2, info_2 = env_2.reset(seed=ROLLOUT_SEED)
    assert data_equivalence((obs_1, info_1), (obs_2, info_2), exact=True)
    env_1.action_space.seed(ROLLOUT_SEED)
    for t in range(ROLLOUT_STEPS):
        action = env_1.action_space.sample()
        out_1, out_2 = env_1.step(action), env_2.step(action)
        assert data_equivalence(out_1, out_2, exact=True), f"step {t}: {out_1} != {out_2}"
        assert env_1.observation_space.contains(out_1[0]), f"step {t}: observation outside its space"
        if out_1[2] or out_1[3]:
            env_1.reset(seed=ROLLOUT_SEED)
            env_2.reset(seed=ROLLOUT_SEED)
    env_1.close()
    env_2.close()


@pytest.mark.parametrize("env_id, engine", CASES, ids=CASE_IDS)
def test_pickled_env_resets_and_steps_as_the_original(env_id, engine):
    env = gym.make(env_id, backend=engine, disable_env_checker=True)
    action = env.action_space.sample()
    first = (env.reset(seed=123), env.step(action))
    copy = pickle.loads(pickle.dumps(env))
    again = (copy.reset(seed=123), copy.step(action))
    assert data_equivalence(first, again)
    env.close()
    copy.close()
