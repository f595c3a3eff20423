"""The PyBullet backend on its own: construction, errors, standing, terrain
parameters and partial resets (real PyBullet, no mocks)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest

from skatesim.backends.base import SimulationError
from skatesim.backends.engines import make_backend
from skatesim.backends.mujoco_batch import MujocoBatch
from skatesim.backends.pybullet_batch import AMPLITUDE_CAPACITY, PybulletBatch
from skatesim.description import Body, Geom, Robot, Scene
from skatesim.robots import load_robot
from skatesim.terrain import analytic_height

ROBOTS = ("simple", "robosimian")


@pytest.fixture(scope="module")
def robots():
    return {n: load_robot(n) for n in ROBOTS}


@pytest.mark.parametrize("name", ROBOTS)
def test_builds_on_flat_ground(robots, name):
    robot = robots[name]
    with make_backend("pybullet", Scene(robot), 2) as b:
        assert b.name == "pybullet" and len(b.clients) == 2
        n_links = pb.getNumJoints(b.robots[0], physicsClientId=b.clients[0])
        assert n_links >= len(robot.bodies) - 1
        s = b.state()
        nj = len(robot.joint_names)
        assert s.base_pos.shape == (2, 3) and s.base_quat.shape == (2, 4)
        assert s.joint_pos.shape == (2, nj) and s.joint_vel.shape == (2, nj)
        assert np.allclose(s.base_pos, [0.0, 0.0, robot.standing_height], atol=1e-9)
        assert np.allclose(s.base_quat, [1.0, 0.0, 0.0, 0.0], atol=1e-9)
        assert np.allclose(s.joint_pos, robot.default_joint_vector(), atol=1e-9)
        assert not (s.torso_contact.any() or s.nonskate_contact.any() or s.self_contact.any())
        assert b.references.shape == (2, len(robot.actuators))
        b.set_terrain_params(env_ids=[1], friction=0.7)
        fr = [pb.getDynamicsInfo(b.terrains[i], -1, physicsClientId=b.clients[i])[1] for i in range(2)]
        assert fr == pytest.approx([1.0, 0.7])
        links = range(-1, pb.getNumJoints(b.robots[1], physicsClientId=b.clients[1]))
        assert all(pb.getDynamicsInfo(b.robots[1], l, physicsClientId=b.clients[1])[1] == 1.0 for l in links)


def test_refuses_what_it_cannot_build():
    ball = Body("ball", None, None, geoms=(Geom("sphere", (0.1,)),))
    with pytest.raises(SimulationError, match="inertial"):
        PybulletBatch(Scene(Robot("massless", (ball,), (), (), ())), 1)


@pytest.mark.parametrize("name", ROBOTS)
def test_drop_settles_on_four_wheels(robots, name):
    """Dropped from 5 cm with the servos holding the pose: no NaN, the four
    wheels and nothing else on the ground, torso height within 1 cm of the
    standing height from 1 s to 5 s."""
    robot = robots[name]
    with PybulletBatch(Scene(robot), 1) as b:
        b.reset(base_pos=[0.0, 0.0, robot.standing_height + 0.05])
        heights = []
        for _ in range(int(5.0 / b.scene.control_dt)):
            s = b.step(b.references)
            assert np.all(np.isfinite(s.base_pos)) and np.all(np.isfinite(s.joint_vel))
            heights.append(s.base_pos[0, 2])
        heights = np.array(heights)
        settled = heights[int(1.0 / b.scene.control_dt):]
        assert np.abs(settled - robot.standing_height).max() < 0.01, (settled.min(), settled.max())
        assert not (s.torso_contact[0] or s.nonskate_contact[0] or s.self_contact[0])
        assert b.ground_contacts(0) == sorted(robot.skate_bodies)
        for R, p in b.site_poses(0, robot.skate_sites):
            assert p[2] == pytest.approx(0.12, abs=3e-3)  # wheel centres one radius up
        assert np.abs(s.base_pos[0, :2]).max() < 0.05
        tilt = np.degrees(2 * np.arcsin(np.linalg.norm(s.base_quat[0, 1:3])))
        assert tilt < 1.0


def test_contact_flags(robots):
    robot = robots["robosimian"]
    q = robot.default_joint_vector()
    q[robot.joint_names.index("fr_j1")] += 0.6  # front-right and rear-right wheels
    q[robot.joint_names.index("rr_j1")] -= 0.7  # overlap by about 3 cm
    for engine in (MujocoBatch, PybulletBatch):
        with engine(Scene(robot), 2) as b:
            b.reset(env_ids=[0], base_pos=[0.0, 0.0, 0.1])  # torso pressed into the ground
            b.reset(env_ids=[1], base_pos=[0.0, 0.0, 2.0], joint_pos=q)
            s = b.step(b.references)
            assert list(s.torso_contact) == [True, False], engine.name
            assert list(s.nonskate_contact) == [True, False], engine.name
            assert s.self_contact[1], engine.name


def test_set_terrain_params_and_subset_reset(robots, sinusoid):
    robot = robots["simple"]
    # raised so that the grid's mid-range is well off zero: PyBullet centres a field on it
    lift = 0.2
    base = sinusoid(0.1)
    scene = Scene(robot, terrain=replace(base, heights=base.heights + lift))

    def height(x, y, scale=1.0, shift=(0.0, 0.0)):
        return scale * (analytic_height(base, x, y, shift=shift) + lift)

    pts = np.array([[3.0, 2.0], [-2.5, -4.0], [7.3, 4.1], [5.55, -2.25]])
    with PybulletBatch(scene, 3) as b:
        b.set_terrain_params(env_ids=[1], friction=0.6, shift=(0.5, -0.3), amplitude_scale=1.5)
        fr = [pb.getDynamicsInfo(b.terrains[i], -1, physicsClientId=b.clients[i])[1] for i in range(3)]
        assert fr == pytest.approx([1.0, 0.6, 1.0])
        exact0 = height(pts[:, 0], pts[:, 1])
        exact1 = height(pts[:, 0], pts[:, 1], 1.5, (0.5, -0.3))
        assert np.allclose(b.ray_heights(0, pts), exact0, atol=2e-3)
        assert np.allclose(b.ray_heights(2, pts), exact0, atol=2e-3)
        assert np.allclose(b.ray_heights(1, pts), exact1, atol=2e-3)
        # past the in-place capacity, then back down, then flat
        for s in (AMPLITUDE_CAPACITY + 1.0, 0.5, 0.0):
            b.set_terrain_params(env_ids=[1], amplitude_scale=s)
            want = height(pts[:, 0], pts[:, 1], s, (0.5, -0.3))
            assert np.allclose(b.ray_heights(1, pts), want, atol=2e-3), s
        b.set_terrain_params(env_ids=[1], amplitude_scale=1.0, shift=(0.0, 0.0))

        # subset reset: envs 0 and 2 keep their state, env 1 goes back to the default
        b.reset(base_pos=[0.0, 0.0, robot.standing_height + 0.2])
        targets = b.references + 0.05
        for _ in range(10):
            before = b.step(targets)
        refs_before = b.references.copy()
        b.reset(env_ids=np.array([False, True, False]))
        after = b.state()
        keep = [0, 2]
        for f in ("base_pos", "base_quat", "base_lin_vel", "joint_pos", "joint_vel"):
            assert np.array_equal(getattr(after, f)[keep], getattr(before, f)[keep]), f
        assert np.allclose(after.base_pos[1], [0.0, 0.0, robot.standing_height])
        assert np.allclose(after.joint_pos[1], robot.default_joint_vector())
        assert np.allclose(after.base_lin_vel[1], 0.0) and np.allclose(after.joint_vel[1], 0.0)
        assert np.array_equal(b.references[keep], refs_before[keep])
        assert np.allclose(b.references[1], robot.default_joint_vector()[b.actuated_index])


@pytest.mark.parametrize("scale", [AMPLITUDE_CAPACITY, 0.5])
def test_ball_rests_on_scaled_field(scale, sinusoid, ball):
    """A ball dropped on the highest sample of a field scaled in place comes to
    rest on it: the field's bounding box covers every scale it holds."""
    terrain = sinusoid(0.3)
    scene = Scene(ball, terrain=terrain)
    i, j = np.unravel_index(np.argmax(terrain.heights), terrain.heights.shape)
    x, y = terrain.x_range[0] + 0.1 * j, terrain.y_range[0] + 0.1 * i
    top = scale * terrain.heights[i, j]
    with PybulletBatch(scene, 1) as b:
        b.set_terrain_params(amplitude_scale=scale)
        b.reset(base_pos=[x, y, top + 0.3])
        for _ in range(25):  # 0.5 s
            s = b.step(np.zeros((1, 0)))
        assert s.base_pos[0, 2] == pytest.approx(top + 0.1, abs=0.01)


def test_joint_limits_hold_and_speeds_are_not_clamped(robots):
    """Limits from the description are enforced; PyBullet's default joint speed
    cap (100 rad/s) is lifted so a fast wheel keeps its speed."""
    robot = robots["simple"]
    with PybulletBatch(Scene(robot, gravity=(0.0, 0.0, 0.0)), 1) as b:
        qd = np.zeros(len(robot.joint_names))
        qd[robot.joint_names.index("fr_wheel")] = 200.0
        b.reset(base_pos=[0.0, 0.0, 3.0], joint_vel=qd)
        target = b.references.copy()
        target[0, b.actuated_joint_names.index("fr_y")] = 0.4  # range is +-0.25
        for _ in range(50):
            s = b.step(target)
        assert s.joint_pos[0, robot.joint_names.index("fr_y")] == pytest.approx(0.25, abs=1e-3)
        assert s.joint_vel[0, robot.joint_names.index("fr_wheel")] == pytest.approx(200.0, rel=1e-3)


def test_matrix_to_quaternion_round_trip():
    from skatesim.rotations import quat_from_matrix
    from skatesim.rotations import quat_to_matrix

    rng = np.random.default_rng(0)
    for q in [*rng.normal(size=(200, 4)), [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 1, 1, 0]]:
        q = np.asarray(q, float) / np.linalg.norm(q)
        R = quat_to_matrix(q)
        assert np.allclose(quat_to_matrix(quat_from_matrix(R)), R, atol=1e-12)
