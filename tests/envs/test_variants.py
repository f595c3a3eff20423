"""The recipe variants beyond the paper (issue 18) change exactly what they say: per-episode
mass and gain scales in the engine (randomised), an amplitude range that opens with the env
steps (curriculum), terrain heights around each skate in the observation (perceptive)."""
import numpy as np
import pytest

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig

MASS, GAIN = (0.7, 1.3), (0.8, 1.2)


def _engine_total_mass(sim, i: int) -> float:
    """Env i's total mass as its engine holds it (not the backend's own bookkeeping)."""
    if sim.name == "mujoco":
        return float(sim.models[i].body_mass.sum())
    import pybullet as pb

    cid, rid = sim.clients[i], sim.robots[i]
    return sum(pb.getDynamicsInfo(rid, k, physicsClientId=cid)[0] for k in range(-1, pb.getNumJoints(rid, cid)))


def _zero_step(env, times: int = 1):
    for _ in range(times):
        env.step(np.zeros((env.num_envs, env.num_actions)))


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_randomised_masses_and_gains_differ_per_env_and_per_episode_within_the_range(backend):
    cfg = EnvConfig.for_task("skate-to-goal", system="fs-cs", backend=backend, num_envs=3, episode_length=2,
                             mass_scale_range=MASS, gain_scale_range=GAIN)
    env = SkateBatchEnv(cfg)
    nominal = SkateBatchEnv(cfg.replace(mass_scale_range=None, gain_scale_range=None, num_envs=1))
    m0 = _engine_total_mass(nominal.sim, 0)
    nominal.close()
    first = [_engine_total_mass(env.sim, i) / m0 for i in range(3)]
    np.testing.assert_allclose(first, env.sim.mass_scale, rtol=1e-9)  # the engine holds each env's own draw
    assert len(set(np.round(first, 9))) == 3 and all(MASS[0] <= s <= MASS[1] for s in first)
    gains = env.sim.gain_scale.copy()
    assert len(set(gains)) == 3 and np.all((GAIN[0] <= gains) & (gains <= GAIN[1]))
    if backend == "mujoco":  # the servos' kp in each model copy
        kp = np.array([m.actuator_gainprm[0, 0] for m in env.sim.models])
        np.testing.assert_allclose(kp / env.sim.model.actuator_gainprm[0, 0], gains)
    _zero_step(env, 2)  # every episode ends (length 2): new draws
    second = [_engine_total_mass(env.sim, i) / m0 for i in range(3)]
    assert all(abs(a - b) > 1e-6 for a, b in zip(first, second))
    assert all(MASS[0] <= s <= MASS[1] for s in second) and not np.allclose(env.sim.gain_scale, gains)
    env.close()


def test_randomisation_off_draws_exactly_as_before_and_exact_resume_keeps_the_draws():
    cfg = EnvConfig.for_task("skate-to-goal", system="fs-cs", num_envs=2, episode_length=3)
    plain, rand = SkateBatchEnv(cfg), SkateBatchEnv(cfg.replace(mass_scale_range=MASS))
    assert np.array_equal(plain.sim.shift, rand.sim.shift)  # dynamics are drawn after the rest
    saved = rand.get_state()
    _zero_step(rand, 3)
    rand.set_state(saved)
    np.testing.assert_array_equal(rand.sim.mass_scale, saved["dynamics"][0])
    np.testing.assert_allclose([m.body_mass.sum() for m in rand.sim.models],
                               saved["dynamics"][0] * rand.sim.model.body_mass.sum())
    plain.close()
    rand.close()


def test_curriculum_opens_the_amplitude_range_linearly_with_env_steps():
    lo, hi, T = 0.02, 0.2, 64
    cfg = EnvConfig.for_task("skate-to-goal", system="fs-cs", num_envs=4, episode_length=1, terrain_amplitude=hi,
                             terrain_amplitude_range=(lo, hi), amplitude_curriculum_steps=T)
    env = SkateBatchEnv(cfg)
    assert env.amplitude_range() == (lo, lo)
    np.testing.assert_allclose(env.sim.amplitude_scale * hi, lo)  # the first episodes: the range's bottom
    for k in range(1, 20):
        _zero_step(env)  # one step ends every episode: each reset draws from the range at that step
        expect_hi = lo + (hi - lo) * min(1.0, 4 * k / T)
        assert env.amplitude_range() == pytest.approx((lo, expect_hi))
        amps = env.sim.amplitude_scale * hi
        assert np.all((amps >= lo - 1e-12) & (amps <= expect_hi + 1e-12))
    assert env.amplitude_range() == pytest.approx((lo, hi))
    env.close()
    with pytest.raises(ValueError, match="amplitude_curriculum_steps.*needs terrain_amplitude_range"):
        EnvConfig.for_task("skate-to-goal", amplitude_curriculum_steps=10)


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_perceptive_observation_is_the_height_field_around_each_skate(backend):
    from skatesim.terrain import interpolate_height

    r = 0.1
    cfg = EnvConfig.for_task("skate-to-goal", system="fs-cs", backend=backend, num_envs=2, height_scan_radius=r)
    env, blind = SkateBatchEnv(cfg), SkateBatchEnv(cfg.replace(height_scan_radius=0.0))
    assert env.num_obs == blind.num_obs + 20
    assert env.layout.names[blind.num_obs] == "height_fr_c" and env.layout.names[-1] == "height_fl_yn"
    _zero_step(env, 5)
    obs = env.observe()
    assert env.layout.names[:blind.num_obs] == blind.layout.names  # the blind entries first, unchanged
    sites = list(env.robot.skate_sites)
    ring = np.array([[0, 0], [r, 0], [-r, 0], [0, r], [0, -r]])
    for i in range(2):
        skate_xy = np.array([p[:2] for _, p in env.sim.site_poses(i, sites)])  # the engine's own skate sites
        pts = (skate_xy[:, None] + ring[None]).reshape(-1, 2)
        sx, sy = env.sim.shift[i]
        expect = interpolate_height(env.terrain, pts[:, 0] - sx, pts[:, 1] - sy) * env.sim.amplitude_scale[i]
        np.testing.assert_allclose(obs[i, blind.num_obs:], expect, atol=1e-5)
        assert np.ptp(expect) > 1e-4  # a real terrain under the skates, not zeros
    env.close()
    blind.close()


def test_a_checkpoint_of_another_observation_size_is_refused_and_evaluation_drops_training_draws(tmp_path):
    from skatesim.envs.vec_env import SkateVecEnv
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.evaluation.evaluate import _configs_for
    from skatesim.train.ppo.policy import load_policy
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import CheckpointError, latest_checkpoint

    env = EnvConfig.for_task("skate-to-goal", system="fs-cs", num_envs=2, episode_length=10, mass_scale_range=MASS,
                             gain_scale_range=GAIN, terrain_amplitude=0.2, terrain_amplitude_range=(0.0, 0.2),
                             amplitude_curriculum_steps=100)
    train(TrainConfig(env=env, total_steps=48, seed=0), tmp_path / "blind", quiet=True)
    ckpt = latest_checkpoint(tmp_path / "blind")
    vec = SkateVecEnv(env.replace(height_scan_radius=0.1))
    with pytest.raises(CheckpointError, match=r"observation shape \(50,\).*observation shape \(70,\)"):
        load_policy(ckpt, env=vec)
    vec.close()
    for cfg, _ in _configs_for(ckpt, "mujoco", 2, None, 0, {}):  # nominal dynamics, no curriculum
        assert (cfg.mass_scale_range, cfg.gain_scale_range, cfg.amplitude_curriculum_steps) == (None, None, 0)
