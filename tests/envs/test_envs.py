"""The tasks as environments: Gymnasium and rsl_rl interfaces, spaces, rewards,
termination, the divergence guard and seeding, on real physics."""
import warnings

import gymnasium as gym
import numpy as np
import pytest

import skatesim
from skatesim.action_spaces import ActionError
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.envs.registration import env_ids
from skatesim.tasks.skate_to_goal import SkateToGoal

skatesim.register_envs()


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
@pytest.mark.parametrize("env_id", env_ids())
def test_check_env_passes(env_id, backend):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, backend=backend, ik_mode="cache")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum).*")
        check_env(env.unwrapped, skip_render_check=backend == "pybullet")
    env.close()


@pytest.mark.slow
def test_stable_baselines3_ppo_trains_on_registered_env():
    from stable_baselines3 import PPO

    env = gym.make("skatesim/SkateStraight-SS-v0")
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=2000)
    assert model.num_timesteps >= 2000
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def _zero_noise(**kw):
    return EnvConfig(num_envs=1, init_joint_noise=0.0, init_velocity_noise=0.0, **kw)


def test_ss_and_fscs_observations_have_identical_layout():
    ss = SkateBatchEnv(_zero_noise(system="ss"))
    fs = SkateBatchEnv(_zero_noise(system="fs-cs", ik_mode="cache"))
    assert ss.layout == fs.layout  # names and units, entry by entry
    o_ss, o_fs = ss.reset(seed=3)[0], fs.reset(seed=3)[0]
    tol = {"m": 0.02, "1": 1e-3, "rad": 0.01, "m/s": 0.05, "rad/s": 0.05}
    for i, (name, unit) in enumerate(zip(ss.layout.names, ss.layout.units)):
        assert abs(o_ss[i] - o_fs[i]) <= tol[unit], (name, o_ss[i], o_fs[i])


@pytest.mark.parametrize("system", ["ss", "fs-js"])
def test_skate_straight_reward_is_x_displacement_over_dt(system):
    env = SkateBatchEnv(EnvConfig(system=system, num_envs=2))
    env.reset(seed=1)
    zero = np.zeros((2, env.num_actions))
    for _ in range(30):
        x0 = env.state.base_pos[:, 0].copy()
        _, r, term, trunc, _ = env.step(zero)
        assert not (term | trunc).any()
        np.testing.assert_allclose(r, (env.state.base_pos[:, 0] - x0) / env.control_dt, rtol=0, atol=1e-12)


def test_skate_to_goal_success_exactly_below_radius():
    task = SkateToGoal(control_dt=0.02, goal=(5.0, 0.0), success_radius=0.2)
    pos = np.array([[4.8001, 0, 0.8], [4.8, 0, 0.8], [5.0, 0.1999, 0.8], [5.0, -0.2, 0.8], [5.0, 0.0, 0.8]])
    assert task.success(pos).tolist() == [True, False, True, False, True]
    prev = np.array([[0.0, 0.0, 0.8]])
    now = np.array([[1.0, 0.0, 0.8]])
    assert task.reward(prev, now)[0] == pytest.approx(1.0)  # 5 m -> 4 m away
    obs = task.observe(now, np.array([[1.0, 0, 0, 0]]))
    assert obs[0].tolist() == pytest.approx([5.0, 0.0, 0.0, -4.0, 0.0])


def test_skate_to_goal_episode_ends_on_success():
    env = SkateBatchEnv(EnvConfig.for_task("skate-to-goal", num_envs=1, goal=(0.1, 0.0)))
    env.reset(seed=0)
    _, _, term, _, info = env.step(np.zeros((1, env.num_actions)))
    assert term[0] and info["success"][0]
    assert info["episodes"]["success"][0]


def test_success_bonus_is_paid_on_the_step_that_reaches_the_goal_only():
    task = SkateToGoal(control_dt=0.02, goal=(5.0, 0.0), success_radius=0.2, success_bonus=2.0)
    prev = np.array([[4.0, 0.0, 0.8], [4.5, 0.0, 0.8]])
    now = np.array([[4.85, 0.0, 0.8], [4.75, 0.0, 0.8]])  # inside the circle; 0.25 m short of the goal
    np.testing.assert_allclose(task.reward(prev, now), [0.85 + 2.0, 0.25], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="success_bonus"):
        SkateToGoal(control_dt=0.02, success_bonus=-1.0)


def test_success_bonus_reaches_the_env_reward_and_not_the_evaluation():
    from skatesim.train.evaluation.evaluate import evaluation_env

    cfg = EnvConfig.for_task("skate-to-goal", num_envs=1, goal=(0.1, 0.0))
    plain, bonus = (SkateBatchEnv(cfg.replace(success_bonus=b)) for b in (0.0, 3.0))
    rewards = []
    for env in (plain, bonus):
        env.reset(seed=0)
        _, r, term, _, _ = env.step(np.zeros((1, env.num_actions)))
        assert term[0]
        rewards.append(r[0])
    assert rewards[1] - rewards[0] == pytest.approx(3.0, abs=1e-12)
    assert evaluation_env(cfg.replace(success_bonus=3.0), "pybullet", seed=1).success_bonus == 0.0


def test_a_tighter_training_circle_ends_training_episodes_and_not_the_evaluations():
    from skatesim.train.evaluation.evaluate import evaluation_env

    cfg = EnvConfig.for_task("skate-to-goal", num_envs=1, goal=(0.15, 0.0))  # 0.15 m away: inside 0.2, not 0.1
    ended = []
    for radius in (0.2, 0.1):
        env = SkateBatchEnv(cfg.replace(success_radius=radius))
        env.reset(seed=0)
        _, _, term, _, _ = env.step(np.zeros((1, env.num_actions)))
        ended.append(bool(term[0]))
    assert ended == [True, False]
    assert evaluation_env(cfg.replace(success_radius=0.1), "mujoco", seed=1).success_radius == 0.2  # the task's


def test_wrong_actions_raise_clear_errors():
    env = SkateBatchEnv(EnvConfig(num_envs=2))
    with pytest.raises(ActionError, match=r"shape \(2, 8\)"):
        env.step(np.zeros((2, 5)))
    with pytest.raises(ActionError, match=r"\{-1, 0, 1\}.*2"):
        env.step(np.full((2, 8), 2))
    g = gym.make("skatesim/SkateStraight-SS-v0")
    g.reset(seed=0)
    with pytest.raises(ValueError, match="MultiDiscrete"):
        g.unwrapped.step(np.full(8, 3))


def _nan_after_next_step(env: SkateBatchEnv, i: int):
    """Make the backend's next steps return env ``i`` with a NaN joint velocity; returns the real step."""
    real_step = env.sim.step

    def poisoned(targets):
        s = real_step(targets)
        s.joint_vel[i, 0] = np.nan
        return s

    env.sim.step = poisoned
    return real_step


def test_injected_nan_resets_only_that_env_and_is_counted():
    env = SkateBatchEnv(EnvConfig(num_envs=3))
    env.reset(seed=0)
    zero = np.zeros((3, env.num_actions))
    for _ in range(20):
        env.step(zero)
    real_step = _nan_after_next_step(env, 1)
    lengths_before = env.episode_length.copy()
    obs, r, term, trunc, info = env.step(zero)
    env.sim.step = real_step
    assert info["diverged"].tolist() == [False, True, False]
    assert env.divergence_count == 1
    assert np.isfinite(obs).all() and np.isfinite(r).all()
    assert env.episode_length[1] == 0 and env.episode_length[0] == lengths_before[0] + 1


def test_divergence_warning_says_why_each_env_was_reset(caplog):
    """A finite state that is too fast (a robot falling freely off the height field looks like
    this) and a state that is not finite are told apart in the warning."""
    env = SkateBatchEnv(EnvConfig(num_envs=3, num_threads=1))
    zero = np.zeros((3, env.num_actions), dtype=int)
    env.step(zero)
    s = env.sim.state()
    fall = np.zeros((3, 3))
    fall[1, 2] = 60.0  # env 1 flies up at 60 m/s, away from the ground: 59.8 after one 0.02 s step of gravity
    env.sim.reset(None, base_pos=s.base_pos, base_quat=s.base_quat, joint_pos=s.joint_pos, base_lin_vel=fall)
    _nan_after_next_step(env, 2)
    with caplog.at_level("WARNING", logger="skatesim.env"):
        *_, info = env.step(zero)
    assert info["diverged"].tolist() == [False, True, True]
    line = caplog.records[-1].getMessage()
    assert "env 1: base speed 59.8 m/s" in line and "over max_base_speed 50" in line and "at base z" in line
    assert "env 2: a state not finite" in line and "env 0" not in line


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_same_seed_same_first_observations(backend):
    def first_obs(seed):
        env = SkateBatchEnv(EnvConfig.for_task("skate-to-goal", num_envs=2, backend=backend, seed=seed))
        rng = np.random.default_rng(0)
        out = [env.observe()]
        for _ in range(99):
            out.append(env.step(rng.integers(-1, 2, size=(2, env.num_actions)))[0])
        env.close()
        return np.stack(out)

    a, b, c = first_obs(7), first_obs(7), first_obs(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_rsl_rl_vec_env_contract():
    import torch

    from skatesim.envs.vec_env import SkateVecEnv

    env = SkateVecEnv(EnvConfig(num_envs=4, episode_length=5))
    obs = env.get_observations()
    assert obs["policy"].shape == (4, env.num_obs)
    env.episode_length_buf = torch.tensor([0, 1, 2, 4])
    o, r, d, extras = env.step(torch.zeros(4, env.num_actions))
    assert d.tolist() == [0, 0, 0, 1]
    assert extras["time_outs"].tolist() == [0, 0, 0, 1]
    assert "log" in extras and env.episode_length_buf.tolist() == [1, 2, 3, 0]
