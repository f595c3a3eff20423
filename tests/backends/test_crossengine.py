"""The same description in MuJoCo and PyBullet: the physics has to agree.

Each check compares both engines with the description (or an analytic
answer), never one engine with itself. The figures these tests measure are
printed in pytest's terminal summary (``record_figure`` in conftest.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from skatesim.backends.engines import make_backend
from skatesim.backends.mujoco_batch import MujocoBatch
from skatesim.backends.pybullet_batch import PybulletBatch, armature_augmentation
from skatesim.crosscheck import G, free_fall, slope_acceleration
from skatesim.description import Scene
from skatesim.rotations import quat_to_matrix
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import load_robot
from skatesim.terrain import analytic_height, interpolation_bound

ENGINES = (MujocoBatch, PybulletBatch)  # the pairwise comparisons below


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.abs(b).max()
    return np.abs(a - b).max() / scale if scale > 0 else np.abs(a).max()


# -- (a) masses and inertias read back from the engines ---------------------
@pytest.mark.parametrize("robot_name", ["simple", "robosimian"])
def test_mass_properties_match_description(backend_name, robot_name, record_figure):
    robot = load_robot(robot_name)
    with make_backend(backend_name, Scene(robot), 1) as batch:
        props = batch.mass_properties()
    rel = 1e-6 if backend_name == "warp" else 1e-9  # MuJoCo Warp holds the model in float32
    worst = 0.0
    for b in robot.bodies:
        mass, inertia = props[b.name]
        want_m = 0.0 if b.inertial is None else b.inertial.mass
        want_I = np.zeros((3, 3)) if b.inertial is None else b.inertial.matrix
        if backend_name == "pybullet":
            # the engine holds the armature as extra link inertia (see pybullet_batch)
            inertia = inertia - armature_augmentation(b)
        assert mass == pytest.approx(want_m, rel=rel, abs=1e-12), b.name
        assert np.allclose(inertia, inertia.T, atol=1e-15)
        if b.inertial is None:
            assert np.abs(inertia).max() < 1e-12, b.name
        else:
            err = _rel(inertia, want_I)
            assert err < rel, (b.name, inertia, want_I)
            worst = max(worst, err)
    record_figure(f"inertia rel. error {backend_name}/{robot_name}", worst)


def test_armature_augmentation_is_what_pybullet_adds():
    """Robosimian's limb links really carry 0.2 kg m^2 more about their axis."""
    robot = load_robot("robosimian")
    with PybulletBatch(Scene(robot), 1) as batch:
        props = batch.mass_properties()
    b = robot.body("fr_link3")
    n = np.asarray(b.joints[0].axis)
    added = n @ (props[b.name][1] - b.inertial.matrix) @ n
    assert added == pytest.approx(b.joints[0].armature, rel=1e-9)


# -- (b) forward kinematics -------------------------------------------------
def _random_configs(robot, n, rng):
    lo = np.array([j.range[0] if j.range else -math.pi for j in robot.joints])
    hi = np.array([j.range[1] if j.range else math.pi for j in robot.joints])
    return lo + (hi - lo) * rng.random((n, len(lo)))


def _random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.mark.parametrize("robot_name", ["simple", "robosimian"])
def test_forward_kinematics_agree(robot_name, record_figure):
    """100 random joint configurations (root at identity for half of them, at a
    random pose for the rest): every site and body frame agrees between the
    engines and with the description's own FK."""
    robot = load_robot(robot_name)
    rng = np.random.default_rng(1)
    qs = _random_configs(robot, 100, rng)
    fk = ForwardKinematics(robot)
    sites = [s.name for b in robot.bodies for s in b.sites]
    mj, pyb = MujocoBatch(Scene(robot), 1), PybulletBatch(Scene(robot), 1)
    worst_pos = worst_rot = 0.0
    try:
        for k, q in enumerate(qs):
            if k < 50:
                pos, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
            else:
                pos, quat = rng.uniform(-1, 1, 3), _random_quat(rng)
            for b in (mj, pyb):
                b.reset(base_pos=pos, base_quat=quat, joint_pos=q)
            pm, pp = mj.site_poses(0, sites), pyb.site_poses(0, sites)
            R0 = quat_to_matrix(quat)
            for name, (Rm, xm), (Rp, xp) in zip(sites, pm, pp):
                Rf, xf = fk.site(q, name)
                Rf, xf = R0 @ Rf, pos + R0 @ xf
                worst_pos = max(worst_pos, np.abs(xm - xp).max(), np.abs(xp - xf).max())
                worst_rot = max(worst_rot, np.abs(Rm - Rp).max(), np.abs(Rp - Rf).max())
            d = mj.data_for(0)
            for body in robot.bodies:
                Rp, xp = pyb.body_frame(0, body.name)
                worst_pos = max(worst_pos, np.abs(d.body(body.name).xpos - xp).max())
                worst_rot = max(worst_rot, np.abs(d.body(body.name).xmat.reshape(3, 3) - Rp).max())
    finally:
        mj.close()
        pyb.close()
    record_figure(f"FK max position error {robot_name} (m)", worst_pos)
    record_figure(f"FK max rotation entry error {robot_name}", worst_rot)
    assert worst_pos < 1e-6
    assert worst_rot < 1e-6


def test_state_round_trip(backend_name):
    """The base state given to reset comes back from state(): the root body
    frame origin (not its COM), (w, x, y, z), world-frame velocities."""
    robot = load_robot("robosimian")
    rng = np.random.default_rng(2)
    q = _random_configs(robot, 1, rng)[0]
    qd = rng.normal(size=len(q))
    pos, quat = np.array([0.3, -0.2, 1.5]), _random_quat(rng)
    quat *= np.sign(quat[0])
    v, w = np.array([0.4, -0.1, 0.2]), np.array([0.3, 0.5, -0.7])
    with make_backend(backend_name, Scene(robot), 2) as b:
        b.reset(env_ids=[1], base_pos=pos, base_quat=quat, joint_pos=q, joint_vel=qd,
                base_lin_vel=v, base_ang_vel=w)
        s = b.state()
    q_out = s.base_quat[1] * np.sign(s.base_quat[1, 0])
    for got, want in ((s.base_pos[1], pos), (q_out, quat), (s.base_lin_vel[1], v),
                      (s.base_ang_vel[1], w), (s.joint_pos[1], q), (s.joint_vel[1], qd)):
        assert np.allclose(got, want, atol=1e-9), (got, want)


# -- (c) terrain heights ----------------------------------------------------
SHIFT, SCALE = (0.5, -0.3), 1.5


def test_terrain_heights_agree(sinusoid, probe_xy, record_figure):
    """Ray-cast heights at 200 random points, env 0 as built and env 1 shifted
    by (0.5, -0.3) with amplitude x1.5, against h = A/2 (sin(x+px) + sin(y+py)).

    Both engines interpolate linearly on triangles of the grid, within
    ``interpolation_bound`` of the formula (s A d^2 / 8 for this separable
    sinusoid). Allowed: 2 mm plus that bound against the formula, 2 mm plus
    twice the bound between engines (their diagonals may differ)."""
    terrain = sinusoid(0.1)
    scene = Scene(load_robot("simple"), terrain=terrain)
    pts = probe_xy(200, seed=3)
    heights = {}
    for engine in ENGINES:
        with engine(scene, 2) as b:
            b.set_terrain_params(env_ids=[1], shift=SHIFT, amplitude_scale=SCALE)
            heights[engine.name] = (b.ray_heights(0, pts), b.ray_heights(1, pts))
    for env, (s, shift) in enumerate(((1.0, (0.0, 0.0)), (SCALE, SHIFT))):
        exact = analytic_height(terrain, pts[:, 0], pts[:, 1], shift=shift, amplitude_scale=s)
        bound = interpolation_bound(terrain, s)
        h_mj, h_pb = heights["mujoco"][env], heights["pybullet"][env]
        assert np.all(np.isfinite(h_mj)) and np.all(np.isfinite(h_pb))
        for name, h in (("mujoco", h_mj), ("pybullet", h_pb)):
            err = np.abs(h - exact).max()
            record_figure(f"height error {name} env{env} (m)", err)
            assert err < 2e-3 + bound, (name, env, err)
        err = np.abs(h_mj - h_pb).max()
        record_figure(f"height mujoco-pybullet env{env} (m)", err)
        assert err < 2e-3 + 2 * bound


def test_ray_misses_are_nan(backend_name, sinusoid):
    scene = Scene(load_robot("simple"), terrain=sinusoid(0.1))
    with make_backend(backend_name, scene, 1) as b:
        h = b.ray_heights(0, [[20.0, 0.0], [0.0, 0.0], [5.0, 2.0]])  # off grid, robot, terrain
    assert np.isnan(h[0]) and np.isfinite(h[2]), (backend_name, h)
    # MuJoCo C and PyBullet stop at the robot; WarpBatch casts on past it to the ground
    # under it (a known difference of the probe, not of the physics)
    assert np.isnan(h[1]) == (backend_name != "warp"), (backend_name, h)


# -- (d), (e) free bodies ---------------------------------------------------
def test_free_fall(backend_name, record_figure):
    """A sphere whose bottom starts 0.5 m above flat ground follows 0.5 g t^2
    until contact: within 1 % of the fall height at every step (the
    semi-implicit Euler step of both engines drops 0.5 g dt t more), velocity
    g t exactly."""
    h0 = 0.5
    f = free_fall(backend_name, h0)
    t = f["t"]
    assert len(t) > 100 and not f["touched"].any()
    exact = 0.5 * G * t ** 2
    err = np.abs(f["fallen"] - exact)
    record_figure(f"free fall max error {backend_name} (% of fall)", 100 * err.max() / h0)
    record_figure(f"free fall error at contact {backend_name} (% of drop)", 100 * err[-1] / exact[-1])
    assert err.max() < 0.01 * h0
    assert err[-1] < 0.01 * exact[-1]
    # MuJoCo Warp integrates in float32
    assert np.allclose(f["vz"], -G * t, rtol=1e-5 if backend_name == "warp" else 1e-6)


def test_wheel_rolls_down_slope(backend_name, record_figure):
    """RoboSimian's wheel (sphere r 0.12, axle horizontal across the slope) on a
    10 degree slope, made by tilting gravity: the fitted acceleration is
    g sin(theta) / (1 + I / (m r^2)) within 5 %."""
    a, exact = slope_acceleration(backend_name, 10.0)
    # the analytic value from RoboSimian's wheel numbers (m 1.499326 kg, axial I 0.009155 kg m^2)
    assert exact == pytest.approx(G * math.sin(math.radians(10.0)) / (1 + 0.009155 / (1.499326 * 0.12 ** 2)),
                                  rel=1e-6)
    record_figure(f"slope acceleration {backend_name} (m/s^2)", a)
    record_figure("slope acceleration analytic (m/s^2)", exact)
    assert abs(a - exact) < 0.05 * exact, (a, exact)


# -- stance: the two engines stand the robots alike ------------------------
@pytest.mark.parametrize("robot_name", ["simple", "robosimian"])
def test_standing_height_agrees(robot_name, record_figure):
    robot = load_robot(robot_name)
    heights = {}
    for engine in ENGINES:
        with engine(Scene(robot), 1) as b:
            for _ in range(100):  # 2 s
                s = b.step(b.references)
            heights[engine.name] = s.base_pos[0, 2]
    diff = abs(heights["mujoco"] - heights["pybullet"])
    record_figure(f"standing height mujoco-pybullet {robot_name} (m)", diff)
    assert diff < 0.01, heights


# -- whole-robot dynamics -----------------------------------------------------
@pytest.mark.parametrize("robot_name", ["simple", "robosimian"])
def test_free_flight_agrees(robot_name, record_figure):
    """Zero gravity, servos holding the pose, the robot thrown spinning: after
    0.5 s the base state agrees between engines. Exact for the simple robot;
    robosimian's armature adds link inertia in PyBullet (about +5.5 % of the
    whole-body rotational inertia at the nominal pose), hence its looser bound."""
    robot = load_robot(robot_name)
    out = {}
    for engine in ENGINES:
        with engine(Scene(robot, gravity=(0.0, 0.0, 0.0)), 1) as b:
            b.reset(base_pos=[0.0, 0.0, 3.0], base_lin_vel=[0.5, -0.2, 0.1], base_ang_vel=[0.4, -0.3, 1.0])
            for _ in range(25):
                s = b.step(b.references)
            out[engine.name] = s
    a, c = out["mujoco"], out["pybullet"]
    w_err = np.abs(a.base_ang_vel - c.base_ang_vel).max()
    p_err = np.abs(a.base_pos - c.base_pos).max()
    record_figure(f"free flight angular velocity mujoco-pybullet {robot_name} (rad/s)", w_err)
    record_figure(f"free flight position mujoco-pybullet {robot_name} (m)", p_err)
    tol = 1e-4 if robot_name == "simple" else 1e-2
    assert w_err < tol and p_err < tol
    assert np.abs(a.base_lin_vel - c.base_lin_vel).max() < tol


@pytest.mark.parametrize("robot_name, steps", [("simple", {"_phi": 0.2, "_y": 0.05}),
                                                ("robosimian", {"_j7": 0.2, "_j1": 0.1})])
def test_servo_step_response_agrees(robot_name, steps, record_figure):
    """Standing robot, step changes of some servo targets (slewed at 1 rad/s or
    m/s): the joint trajectories over 1 s agree between engines."""
    robot = load_robot(robot_name)
    traj = {}
    for engine in ENGINES:
        with engine(Scene(robot), 1) as b:
            for _ in range(25):
                b.step(b.references)
            target = b.references.copy()
            for k, n in enumerate(b.actuated_joint_names):
                target[0, k] += sum(d for suffix, d in steps.items() if n.endswith(suffix))
            traj[engine.name] = np.array([b.step(target).joint_pos[0, b.actuated_index] for _ in range(50)])
            final_err = np.abs(traj[engine.name][-1] - target[0]).max()
            assert final_err < 0.02, (engine.name, final_err)
    err = np.abs(traj["mujoco"] - traj["pybullet"]).max()
    record_figure(f"servo step response mujoco-pybullet {robot_name} (rad or m)", err)
    assert err < 0.01
