"""Deployable exports: the policy as one ONNX file, the scene as MJCF, the robot as URDF."""
import shutil

import numpy as np
import pytest

from skatesim.envs.config import EnvConfig
from skatesim.train.config import PPOConfig, TrainConfig
from skatesim.train.runner import train


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ss"
    cfg = TrainConfig(env=EnvConfig(num_envs=8, episode_length=50), ppo=PPOConfig(steps_per_update=256),
                      total_steps=256, save_interval=1)
    train(cfg, out, quiet=True)
    return out


def _observations(policy, env, n, seed=0):
    rng = np.random.default_rng(seed)
    base = env.core.observe()
    return (base + rng.normal(0, 0.3, size=(n, base.shape[1]))).astype(np.float32)


def test_onnx_is_one_file_with_dynamic_batch_equal_to_torch(tiny_run, tmp_path):
    import onnxruntime as ort

    from skatesim.train.export import export_onnx
    from skatesim.train.policy import checkpoint_path, load_policy

    path = export_onnx(tiny_run, tmp_path / "made" / "policy.onnx")
    assert sorted(p.name for p in path.parent.iterdir()) == ["policy.onnx"]  # no policy.onnx.data
    alone = tmp_path / "elsewhere" / "moved.onnx"
    alone.parent.mkdir()
    shutil.copy(path, alone)
    shutil.rmtree(path.parent)
    policy, env = load_policy(checkpoint_path(tiny_run), num_envs=1)
    sess = ort.InferenceSession(str(alone))
    assert [i.name for i in sess.get_inputs()] == ["obs"] and [o.name for o in sess.get_outputs()] == ["actions"]
    for batch in (1, 201):
        obs = _observations(policy, env, batch, seed=batch)
        onnx_actions = sess.run(None, {"obs": obs})[0]
        assert onnx_actions.shape == (batch, env.num_actions)
        assert set(np.unique(onnx_actions)) <= {-1.0, 0.0, 1.0}
        np.testing.assert_array_equal(onnx_actions, policy.act(obs))


def test_onnx_gymnasium_convention_writes_multidiscrete_indices(tiny_run, tmp_path):
    import onnxruntime as ort

    from skatesim.train.export import export_onnx
    from skatesim.train.policy import checkpoint_path, load_policy

    path = export_onnx(tiny_run, tmp_path / "gym.onnx", action_convention="gymnasium")
    policy, env = load_policy(checkpoint_path(tiny_run), num_envs=1)
    obs = _observations(policy, env, 50)
    idx = ort.InferenceSession(str(path)).run(None, {"obs": obs})[0]
    assert idx.dtype == np.int64
    np.testing.assert_array_equal(idx, policy.act(obs).astype(np.int64) + 1)
    import gymnasium as gym

    space = gym.spaces.MultiDiscrete([3] * env.num_actions)
    assert all(space.contains(a) for a in idx)
