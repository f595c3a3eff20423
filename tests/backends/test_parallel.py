"""Worker processes (backends/parallel.py): the same physics as one process, bit
for bit, and errors in a worker reach the caller with their cause."""
from __future__ import annotations

import numpy as np
import pytest

from skatesim.backends.base import SimulationError
from skatesim.backends.engines import make_backend
from skatesim.description import Scene, Terrain
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.robots import load_robot


def _terrain():
    x = np.arange(-3.0, 8.0 + 1e-9, 0.1)
    y = np.arange(-4.0, 4.0 + 1e-9, 0.1)
    X, Y = np.meshgrid(x, y)
    return Terrain(heights=0.05 * np.sin(X + 0.3) * np.cos(0.5 * Y) + 0.01 * X, x_range=(-3.0, 8.0),
                   y_range=(-4.0, 4.0))


def test_worker_batch_matches_one_process_bit_for_bit():
    scene = Scene(load_robot("robosimian"), terrain=_terrain())
    n = 5  # uneven split: slices of 2 and 3 (ids 0-1 and 2-4)
    rng = np.random.default_rng(0)
    single = make_backend("pybullet", scene, n)
    split = make_backend("pybullet", scene, n, workers=2)
    try:
        assert [b - a for a, b in split._slices] == [2, 3]
        shift = rng.uniform(-0.5, 0.5, (n, 2))
        for b in (single, split):
            b.set_terrain_params(friction=[0.5, 0.7, 0.9, 1.0, 0.6], shift=shift)
            b.set_terrain_params([1, 3], amplitude_scale=[1.5, 0.5])  # one env in each worker
        q0 = single.state().joint_pos
        targets = [q0[:, single.actuated_index] + 0.05 * np.sin(0.3 * k) for k in range(12)]
        for k, t in enumerate(targets):
            if k == 6:  # a partial reset that spans both workers
                for b in (single, split):
                    b.reset([1, 2], base_pos=[[0.2, 0.1, 1.0], [0.0, -0.2, 1.0]])
            s1, s2 = single.step(t), split.step(t)
            for f in ("base_pos", "base_quat", "base_lin_vel", "joint_pos", "joint_vel", "torso_contact",
                      "nonskate_contact", "self_contact"):
                np.testing.assert_array_equal(getattr(s1, f), getattr(s2, f), err_msg=f"{f} at step {k}")
        # calls that concern one environment go to the worker that holds it
        xy = np.array([[0.5, 0.5], [2.0, -1.0]])
        np.testing.assert_array_equal(single.ray_heights(3, xy), split.ray_heights(3, xy))
        m1, m2 = single.mass_properties(), split.mass_properties()
        assert m1.keys() == m2.keys() and all(m1[k][0] == m2[k][0] for k in m1)
        np.testing.assert_array_equal(single.state().base_pos, split.state().base_pos)
    finally:
        single.close()
        split.close()
    assert not any(p.is_alive() for p in split._procs)


def test_worker_failure_names_its_cause():
    scene = Scene(load_robot("simple"))
    with pytest.raises(SimulationError, match=r"worker 0 .*failed:[\s\S]*no_such_option"):
        make_backend("pybullet", scene, 2, workers=2, no_such_option=1)
    with make_backend("pybullet", scene, 2, workers=2) as b:
        with pytest.raises(SimulationError, match=r"env ids \[7\] out of range"):
            b.ray_heights(7, np.zeros((1, 2)))
        with pytest.raises(SimulationError, match="targets must have shape"):
            b.step(np.zeros((3, b.num_actuators)))


def test_env_with_workers_gives_the_same_episode():
    cfg = EnvConfig(system="fs-js", backend="pybullet", num_envs=4, seed=4, episode_length=8)
    runs = []
    for workers in (1, 2):
        env = SkateBatchEnv(cfg.replace(num_workers=workers))
        try:
            obs = [env.reset(seed=4)]
            rng = np.random.default_rng(1)
            for _ in range(10):  # crosses an episode end: auto reset in both workers
                obs.append(env.step(rng.integers(-1, 2, size=(4, env.num_actions)))[0])
            runs.append(np.array(obs))
        finally:
            env.sim.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_num_workers_must_be_positive():
    with pytest.raises(ValueError, match="num_workers"):
        EnvConfig(num_workers=0)
    for bad in (0, -2, 1.5):
        with pytest.raises(SimulationError, match="workers must be a positive integer"):
            make_backend("pybullet", Scene(load_robot("simple")), 2, workers=bad)
