"""The Gymnasium surface's contract beyond Gymnasium's own checks: ids refuse kwargs that
contradict them or that they would ignore, the vector env enforces reset-before-step and
refuses work after close like Gymnasium's vector envs, and a pickled env continues its
episode bit for bit as the original does, on real MuJoCo and PyBullet physics."""
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.utils.env_checker import data_equivalence

import skatesim
from skatesim.envs.gym_env import SkateEnv
from skatesim.envs.registration import env_ids

gym.register_envs(skatesim)

SS = "skatesim/SkateStraight-SS-v0"


def _one_line_error(call, *needles):
    """Run ``call``; it must raise a one-line ValueError containing every needle."""
    with pytest.raises(ValueError) as err:
        call()
    msg = str(err.value)
    assert "\n" not in msg, msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"
    return msg


@pytest.mark.parametrize("kwarg, value, other_id", [
    ("system", "fs-js", "skatesim/SkateStraight-FSJS-v0"),
    ("task", "skate-to-goal", "skatesim/SkateToGoal-SS-v0"),
])
@pytest.mark.parametrize("mode", ["make", "vector_entry_point", "sync"])
def test_an_id_refuses_a_task_or_system_that_contradicts_it(kwarg, value, other_id, mode):
    make = (lambda: gym.make(SS, **{kwarg: value})) if mode == "make" else (
        lambda: gym.make_vec(SS, num_envs=2, vectorization_mode=mode, **{kwarg: value}))
    _one_line_error(make, SS, f"'{kwarg}'", repr(value), other_id)


def test_an_id_takes_kwargs_that_agree_with_it_and_fills_in_the_rest():
    env = gym.make("skatesim/SkateToGoal-FSJS-v0", task="skate-to-goal", system="fs-js")
    assert env.unwrapped.cfg.system == "fs-js" and env.unwrapped.cfg.task == "skate-to-goal"
    env.close()
    env = SkateEnv(env_id="skatesim/SkateToGoal-FSCS-v0")
    assert (env.cfg.task, env.cfg.system) == ("skate-to-goal", "fs-cs")
    env.close()


def test_gym_make_refuses_num_envs_and_make_vec_takes_it():
    _one_line_error(lambda: gym.make(SS, num_envs=4), SS, "'num_envs'", "make_vec")
    for mode in ("vector_entry_point", "sync"):
        env = gym.make_vec(SS, num_envs=3, vectorization_mode=mode)
        obs, _ = env.reset(seed=0)
        assert env.num_envs == 3 and obs.shape == (3, env.single_observation_space.shape[0])
        assert env.step(env.action_space.sample())[0].shape == obs.shape
        env.close()


@pytest.mark.parametrize("mode", ["make", "vector_entry_point"])
def test_a_kwarg_that_is_no_setting_is_refused_by_name(mode):
    make = (lambda: gym.make(SS, frictoin_range=(0.5, 1.0))) if mode == "make" else (
        lambda: gym.make_vec(SS, num_envs=2, vectorization_mode=mode, frictoin_range=(0.5, 1.0)))
    _one_line_error(make, SS, "'frictoin_range'")


def test_a_name_that_is_no_skatesim_id_is_refused():
    _one_line_error(lambda: SkateEnv(env_id="skatesim/SkateBackwards-SS-v0"), "SkateBackwards", "env_id")


def _vector(n=2, **kwargs):
    return gym.make_vec(SS, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def test_vector_env_step_before_reset_raises_reset_needed():
    env = _vector(3)
    with pytest.raises(ResetNeeded):
        env.step(env.action_space.sample())
    env.reset(seed=0, options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ResetNeeded, match=r"\[1\]"):  # env 1 was never reset
        env.step(env.action_space.sample())
    env.reset(options={"reset_mask": np.array([False, True, False])})
    env.step(env.action_space.sample())
    env.close()


def test_vector_env_reset_and_step_after_close_raise_closed_environment_error():
    env = _vector()
    env.reset(seed=0)
    env.close()
    env.close()  # a second close is allowed
    with pytest.raises(ClosedEnvironmentError, match=r"step\(\) after close"):
        env.step(env.action_space.sample())
    with pytest.raises(ClosedEnvironmentError, match=r"reset\(\) after close"):
        env.reset()
    with pytest.raises(ClosedEnvironmentError, match="pickling after close"):
        pickle.dumps(env)


@pytest.mark.parametrize("wrapped", [True, False])
def test_single_env_after_close_raises_closed_environment_error(wrapped):
    env = gym.make(SS) if wrapped else SkateEnv()
    env.reset(seed=0)
    action = env.action_space.sample()
    env.close()
    env.close()
    with pytest.raises(ClosedEnvironmentError, match=r"step\(\) after close"):
        env.step(action)
    with pytest.raises(ClosedEnvironmentError, match=r"reset\(\) after close"):
        env.reset()
    with pytest.raises(ClosedEnvironmentError, match="pickling after close"):
        pickle.dumps(env)


def _continue_both(env, copy, rng, steps):
    """Step ``env`` and ``copy`` with the same random actions (resetting both, with the
    same seed, where an episode ends); the two lists of step results."""
    out = ([], [])
    for _ in range(steps):
        action = rng.integers(0, 3, size=env.action_space.shape)
        for results, e in zip(out, (env, copy)):
            results.append(e.step(action))
            if results[-1][2] or results[-1][3]:
                results.append(e.reset(seed=11))
    return out


CONTINUE = [(i, {}) for i in env_ids()] + [
    (i, {"ik_mode": mode}) for i in env_ids() if "FSCS" in i for mode in ("function", "cache")]
CONTINUE_IDS = [f"{i.split('/')[1]}-{k.get('ik_mode', 'default')}" for i, k in CONTINUE]


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("env_id, kwargs", CONTINUE, ids=CONTINUE_IDS)
def test_env_unpickled_mid_episode_continues_bit_for_bit(env_id, kwargs, engine):
    # a short episode limit: the continuation passes a truncation and a fresh episode
    env = gym.make(env_id, backend=engine, episode_length=25, **kwargs)
    env.reset(seed=5)
    env.action_space.seed(3)
    rng = np.random.default_rng(0)
    _continue_both(env, env, rng, 15)
    copy = pickle.loads(pickle.dumps(env))
    original, unpickled = _continue_both(env, copy, rng, 30)
    assert data_equivalence(original, unpickled, exact=True)
    # the Gymnasium random streams travel too
    assert data_equivalence(env.action_space.sample(), copy.action_space.sample(), exact=True)
    env.close()
    copy.close()


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_vector_env_unpickled_continues_bit_for_bit_through_autoresets(engine):
    env = _vector(3, backend=engine, episode_length=8, friction_range=(0.5, 1.0))
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.integers(0, 3, size=env.action_space.shape))
    copy = pickle.loads(pickle.dumps(env))
    for t in range(20):  # past each env's autoreset, whose draws come from its own stream
        action = rng.integers(0, 3, size=env.action_space.shape)
        assert data_equivalence(env.step(action), copy.step(action), exact=True), f"step {t}"
    env.close()
    copy.close()
