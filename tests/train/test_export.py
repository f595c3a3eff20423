"""Deployable exports: the policy as one ONNX file, the scene as MJCF, the robot as URDF."""
import shutil

import numpy as np
import pytest

from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.ppo.training import train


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

    from skatesim.train.deploy.onnx_export import export_onnx
    from skatesim.train.ppo.policy import load_policy
    from skatesim.train.runs.checkpoints import checkpoint_path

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

    from skatesim.train.deploy.onnx_export import export_onnx
    from skatesim.train.ppo.policy import load_policy
    from skatesim.train.runs.checkpoints import checkpoint_path

    path = export_onnx(tiny_run, tmp_path / "gym.onnx", action_convention="gymnasium")
    policy, env = load_policy(checkpoint_path(tiny_run), num_envs=1)
    obs = _observations(policy, env, 50)
    idx = ort.InferenceSession(str(path)).run(None, {"obs": obs})[0]
    assert idx.dtype == np.int64
    np.testing.assert_array_equal(idx, policy.act(obs).astype(np.int64) + 1)
    import gymnasium as gym

    space = gym.spaces.MultiDiscrete([3] * env.num_actions)
    assert all(space.contains(a) for a in idx)


# -- the scene as MJCF, the robot as URDF ----------------------------------------

@pytest.mark.parametrize("system, terrain", [("ss", None), ("fs-cs", "0.1"), ("fs-js", None)])
def test_mjcf_export_loads_to_the_backends_model(system, terrain, tmp_path, capsys):
    import mujoco

    from skatesim.backends.mujoco_batch import MujocoBatch
    from skatesim.cli import main
    from skatesim.cli.export import export_scene
    from skatesim.robots import load_robot
    from skatesim.systems import ROBOT_OF_SYSTEM

    argv = ["export", "--mjcf", str(tmp_path / "scene"), "--system", system, "--quiet"]
    assert main(argv + (["--terrain", terrain] if terrain else [])) == 0
    xml = capsys.readouterr().out.strip()
    model = mujoco.MjModel.from_xml_path(xml)
    backend = MujocoBatch(export_scene(load_robot(ROBOT_OF_SYSTEM[system]), terrain), 1)
    ref = backend.model
    for f in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat", "jnt_range",
              "jnt_axis", "dof_armature", "dof_damping", "actuator_gainprm", "actuator_biasprm",
              "actuator_forcerange", "geom_size", "geom_friction", "hfield_data", "hfield_size"):
        np.testing.assert_array_equal(getattr(model, f), getattr(ref, f), err_msg=f)
    assert model.nhfield == (1 if terrain else 0) and model.opt.timestep == ref.opt.timestep
    assert model.opt.integrator == ref.opt.integrator and model.nsensor == ref.nsensor
    backend.close()


def _pybullet_body_frames(path, robot):
    """Link-frame positions of every body in the base frame, PyBullet's FK at the nominal pose."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        rid = pb.loadURDF(str(path), physicsClientId=cid, flags=pb.URDF_USE_INERTIA_FROM_FILE)
        info = [pb.getJointInfo(rid, i, physicsClientId=cid) for i in range(pb.getNumJoints(rid, physicsClientId=cid))]
        link_of = {j[12].decode(): j[0] for j in info}
        joint_of = {j[1].decode(): j[0] for j in info}
        for name, q in zip(robot.joint_names, robot.default_joint_vector()):
            pb.resetJointState(rid, joint_of[name], float(q), physicsClientId=cid)
        # the base's pose is its inertial frame's (principal axes): back to the link frame
        pos, quat = pb.getBasePositionAndOrientation(rid, physicsClientId=cid)
        dyn = pb.getDynamicsInfo(rid, -1, physicsClientId=cid)
        R = np.reshape(pb.getMatrixFromQuaternion(quat), (3, 3)) @ np.reshape(pb.getMatrixFromQuaternion(dyn[4]), (3, 3)).T
        origin = np.array(pos) - R @ np.array(dyn[3])
        frames, masses = {}, {robot.bodies[0].name: dyn[0]}
        for b in robot.bodies[1:]:
            state = pb.getLinkState(rid, link_of[b.name], computeForwardKinematics=True, physicsClientId=cid)
            frames[b.name] = R.T @ (np.array(state[4]) - origin)
            masses[b.name] = pb.getDynamicsInfo(rid, link_of[b.name], physicsClientId=cid)[0]
        total = sum(pb.getDynamicsInfo(rid, i, physicsClientId=cid)[0] for i in range(-1, len(info)))
        return frames, masses, total
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("system", ["ss", "fs-cs"])
def test_urdf_export_loads_in_pybullet_with_masses_and_forward_kinematics(system, tmp_path, capsys):
    from skatesim.cli import main
    from skatesim.kinematics import ForwardKinematics
    from skatesim.robots import load_robot
    from skatesim.systems import ROBOT_OF_SYSTEM

    assert main(["export", "--urdf", str(tmp_path / "robot.urdf"), "--system", system, "--quiet"]) == 0
    path = capsys.readouterr().out.strip()
    robot = load_robot(ROBOT_OF_SYSTEM[system])
    frames, masses, total = _pybullet_body_frames(path, robot)
    fk = ForwardKinematics(robot).bodies(robot.default_joint_vector())
    assert np.abs(robot.default_joint_vector()).max() > 0.1 or system == "ss"  # a pose that bends the limbs
    for b in robot.bodies:
        assert masses[b.name] == pytest.approx(b.inertial.mass if b.inertial else 0.0, rel=1e-12, abs=0), b.name
        if b.parent is not None:
            np.testing.assert_allclose(frames[b.name], fk[b.name][1], rtol=0, atol=1e-6, err_msg=b.name)
    assert total == pytest.approx(robot.total_mass, rel=1e-12)  # no default 1 kg on massless frames
