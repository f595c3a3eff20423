"""The env core on torch tensors against its numpy path, over real CPU backends.

``SkateBatchEnv(cfg, arrays="torch")`` runs the core's per-step array work
(observations and skate kinematics, the action lattice and the IK table, task
rewards and success, termination, the divergence guard) on CPU tensors. Both
cores drive the same engine with the same seeded actions over ~100 steps with
resets (short episodes), and must give the same observations and rewards within
float32 tolerance and the same episode ends. MuJoCo C, and MuJoCo Warp on Warp's
CPU device with 2 worlds (its state handed out as tensors through ``wp.to_torch``).
fs-cs runs the table IK, and the live IK (``function``, ``cache``: the batched Newton
solver, warm starts and memo on tensors) over both engines too.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig

STEPS = 100
EPISODE = 30  # control steps: every env is reset (time-out) three times in STEPS
CASES = [(s, t) for s in ("ss", "fs-cs", "fs-js") for t in ("skate-straight", "skate-to-goal")]


def _config(backend: str, system: str, task: str, ik_mode: str = "table") -> EnvConfig:
    kw = {"num_threads": 1} if backend == "mujoco" else {"device": "cpu"}
    return EnvConfig.for_task(task, system=system, backend=backend, num_envs=2, seed=3,
                              episode_length=EPISODE, ik_mode=ik_mode, **kw)


def _compare_cores(cfg: EnvConfig) -> int:
    """Step a numpy and a torch core side by side; assert agreement; return episode ends seen."""
    ref, dev = SkateBatchEnv(cfg), SkateBatchEnv(cfg, arrays="torch")
    try:
        assert dev.xp.name == "torch" and ref.xp.name == "numpy"
        obs_dev = dev.observe()
        assert isinstance(obs_dev, torch.Tensor) and obs_dev.dtype == torch.float32
        np.testing.assert_allclose(obs_dev.numpy(), ref.observe(), rtol=1e-6, atol=1e-6)
        rng = np.random.default_rng(7)
        ends = 0
        for t in range(STEPS):
            a = rng.integers(-1, 2, size=(cfg.num_envs, ref.num_actions))
            o1, r1, te1, tr1, i1 = ref.step(a)
            o2, r2, te2, tr2, i2 = dev.step(torch.as_tensor(a))
            assert all(isinstance(x, torch.Tensor) for x in (o2, r2, te2, tr2))
            np.testing.assert_allclose(o2.numpy(), o1, rtol=1e-6, atol=1e-6, err_msg=f"obs, step {t}")
            np.testing.assert_allclose(r2.numpy(), r1, rtol=1e-6, atol=1e-6, err_msg=f"reward, step {t}")
            np.testing.assert_array_equal(te2.numpy(), te1, err_msg=f"terminated, step {t}")
            np.testing.assert_array_equal(tr2.numpy(), tr1, err_msg=f"truncated, step {t}")
            assert ("episodes" in i1) == ("episodes" in i2)
            if "episodes" in i1:
                ends += len(i1["episodes"]["ids"])
                np.testing.assert_array_equal(i2["episodes"]["ids"].numpy(), i1["episodes"]["ids"])
                np.testing.assert_allclose(i2["episodes"]["return"].numpy(), i1["episodes"]["return"],
                                           rtol=1e-6, atol=1e-6)
        return ends
    finally:
        ref.close()
        dev.close()


@pytest.mark.parametrize("system,task", CASES)
def test_torch_core_matches_numpy_core_on_mujoco(system, task):
    assert _compare_cores(_config("mujoco", system, task)) >= 2 * (STEPS // EPISODE)


@pytest.mark.parametrize("system,task", CASES)
def test_torch_core_matches_numpy_core_on_warp_cpu(system, task):
    pytest.importorskip("mujoco_warp")
    cfg = _config("warp", system, task)
    assert _compare_cores(cfg) >= 2 * (STEPS // EPISODE)


@pytest.mark.parametrize("mode", ["function", "cache"])
@pytest.mark.parametrize("task", ["skate-straight", "skate-to-goal"])
def test_torch_core_with_live_ik_matches_numpy_core_on_mujoco(mode, task):
    assert _compare_cores(_config("mujoco", "fs-cs", task, mode)) >= 2 * (STEPS // EPISODE)


@pytest.mark.parametrize("mode", ["function", "cache"])
def test_torch_core_with_live_ik_matches_numpy_core_on_warp_cpu(mode):
    pytest.importorskip("mujoco_warp")
    assert _compare_cores(_config("warp", "fs-cs", "skate-to-goal", mode)) >= 2 * (STEPS // EPISODE)


def test_warp_core_state_is_device_tensors_without_a_host_copy():
    """On torch, WarpBatch hands the core tensors on its device; on numpy, host arrays."""
    pytest.importorskip("mujoco_warp")
    env = SkateBatchEnv(_config("warp", "fs-cs", "skate-straight"), arrays="torch")
    try:
        assert env.sim.state_on_device
        assert isinstance(env.state.base_pos, torch.Tensor) and env.state.base_pos.device.type == "cpu"
        env.step(torch.zeros(2, env.num_actions))
        assert isinstance(env.state.joint_pos, torch.Tensor) and env.state.joint_pos.dtype == torch.float64
        # the IK table and the action lattice live on the device too
        assert isinstance(env.actions.index, torch.Tensor)
    finally:
        env.close()


def test_torch_core_resumes_exactly_from_its_saved_state():
    """get_state gives numpy (checkpoints are the same for both cores); set_state puts the
    torch core back so that the next steps repeat bit for bit."""
    cfg = _config("mujoco", "fs-cs", "skate-to-goal")
    env = SkateBatchEnv(cfg, arrays="torch")
    try:
        rng = np.random.default_rng(1)
        acts = [torch.as_tensor(rng.integers(-1, 2, size=(2, env.num_actions))) for _ in range(40)]
        for a in acts[:10]:
            env.step(a)
        saved = env.get_state()
        assert all(isinstance(v, np.ndarray) for v in saved["state"].values())
        first = [env.step(a)[0].clone() for a in acts[10:]]
        env.set_state(saved)
        again = [env.step(a)[0] for a in acts[10:]]
        for x, y in zip(first, again):
            assert torch.equal(x, y)
    finally:
        env.close()


def test_vec_env_hands_tensors_from_a_torch_core():
    """The rsl_rl VecEnv over a torch core returns its tensors (no numpy in between)."""
    from skatesim.envs.vec_env import SkateVecEnv

    vec = SkateVecEnv(_config("mujoco", "ss", "skate-straight"), arrays="torch")
    try:
        assert vec.core.xp.name == "torch"
        obs, rew, dones, extras = vec.step(torch.ones(2, vec.num_actions))
        assert obs["policy"].shape == (2, vec.num_obs) and rew.dtype == torch.float32
        assert dones.dtype == torch.float32 and extras["time_outs"].shape == (2,)
        vec.episode_length_buf = torch.tensor([EPISODE - 1, 0])
        vec.step(torch.zeros(2, vec.num_actions))
        assert vec.completed and isinstance(vec.completed[-1]["return"], np.ndarray)
        assert vec.episode_length_buf.tolist() == [0, 1]  # env 0 timed out and restarted
    finally:
        vec.close()


@pytest.mark.parametrize("ik_mode", ["table", "function", "cache"])
def test_vec_env_picks_torch_for_warp_and_numpy_for_the_cpu_engines(ik_mode):
    from skatesim.arrays import default_arrays

    assert default_arrays(EnvConfig(backend="warp", system="fs-cs", ik_mode=ik_mode)) == "torch"
    assert default_arrays(EnvConfig(backend="warp", system="fs-js")) == "torch"
    assert default_arrays(EnvConfig(backend="mujoco", system="fs-cs", ik_mode=ik_mode)) == "numpy"
    assert default_arrays(EnvConfig(backend="pybullet", system="fs-cs", ik_mode=ik_mode)) == "numpy"


@pytest.mark.parametrize("mode", ["function", "cache"])
def test_live_ik_on_torch_keeps_its_solves_and_warm_starts_on_the_device(mode):
    """Once refused (host-only Newton solver): now the warm starts, the solutions (and the
    cache's memo) are tensors on the core's device, reset with the envs."""
    env = SkateBatchEnv(_config("mujoco", "fs-cs", "skate-straight", mode), arrays="torch")
    try:
        ik = env.actions.ik
        assert ik.mode == mode
        env.step(torch.ones(2, env.num_actions, dtype=torch.int8))
        for a in (ik.warm.q, ik.warm.sens, env.actions.targets()) + ((ik._flat, ik._filled) if mode == "cache" else ()):
            assert isinstance(a, torch.Tensor) and a.device == env.xp.device
        moved = ik.warm.q.clone()
        env.reset_envs(np.array([1]))  # env 1 back at the nominal references, env 0 where it was
        nominal = torch.tensor(ik.kin.nominal_q)
        assert torch.allclose(ik.warm.q[0], moved[0], rtol=0, atol=1e-12)
        assert torch.allclose(ik.warm.q[1], nominal, rtol=0, atol=1e-6)
        assert not torch.allclose(moved[1], nominal, rtol=0, atol=1e-3)
    finally:
        env.close()


def test_bad_arrays_name_is_refused():
    with pytest.raises(ValueError, match=r"arrays = 'jax' must be one of"):
        SkateBatchEnv(_config("mujoco", "ss", "skate-straight"), arrays="jax")


def test_torch_core_refuses_bad_actions_as_the_numpy_core():
    from skatesim.action_spaces import ActionError

    env = SkateBatchEnv(_config("mujoco", "fs-js", "skate-straight"), arrays="torch")
    try:
        with pytest.raises(ActionError, match=r"in \{-1, 0, 1\}, got value\(s\) \[2"):
            env.step(torch.full((2, env.num_actions), 2.0))
        with pytest.raises(ActionError, match=r"shape \(2, 28\)"):
            env.step(torch.zeros(3, env.num_actions))
    finally:
        env.close()


def test_table_lookup_by_lattice_index_is_the_lookup_by_reference_on_numpy_and_torch():
    """TableIK.solve_index (what the action space uses) returns exactly the rows solve(nominal +
    index * eps) does, for every lattice point of every skate, on numpy and on torch."""
    from skatesim.ik import SkateBox, make_ik
    from skatesim.robots import load_robot

    robot = load_robot("robosimian")
    box = SkateBox((0.0, -0.1, 0.0, -0.3), (0.0, 0.1, 0.0, 0.3), (0.01, 0.01, 0.01, 0.01))
    ik = make_ik(robot, "table", box=box)
    ky, kphi = np.meshgrid(np.arange(box.k_lo[1], box.k_hi[1] + 1), np.arange(box.k_lo[3], box.k_hi[3] + 1))
    index = np.zeros((ky.size, 4, 4), dtype=np.int64)
    index[:, :, 1] = ky.reshape(-1, 1)
    index[:, :, 3] = np.roll(kphi.reshape(-1, 1), 7)  # skates' yaw apart from their y
    index[:, 2, 3] = index[::-1, 2, 3]
    by_ref = ik.solve(ik.nominal[None] + index * np.array(box.eps))
    np.testing.assert_array_equal(ik.solve_index(index), by_ref)
    on_torch = ik.solve_index(torch.as_tensor(index))
    assert isinstance(on_torch, torch.Tensor)
    np.testing.assert_array_equal(on_torch.numpy(), by_ref)
