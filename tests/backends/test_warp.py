"""The MuJoCo Warp backend on Warp's CPU device: the same contract as the other engines.

Every comparison is with something independent: MuJoCo C stepping the same
compiled scene (MujocoBatch), an analytic answer, or the description. MJWarp is
float32 and keeps fewer height-field contacts than MuJoCo C, so flat ground is
compared state by state and the sinusoid statistically. Compiled models are
shared per module (each new model shape compiles Warp kernels once; warm runs
load them from the kernel cache, see ``skatesim warp-warmup``).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco_warp")

from skatesim.backends.base import SimulationError# noqa: E402
from skatesim.backends.engines import make_backend
from skatesim.backends.mujoco_batch import MujocoBatch  # noqa: E402
from skatesim.backends.warp_batch import WarpBatch  # noqa: E402
from skatesim.description import Scene  # noqa: E402
from skatesim.robots import load_robot  # noqa: E402
from skatesim.robots.probes import free_ball  # noqa: E402
from skatesim.terrain import analytic_height, interpolation_bound, sinusoid_heightfield  # noqa: E402

DEVICE = "cpu"
FRICTIONS = (1.0, 0.5, 0.8)
BATCH_STATE_ARRAYS = ("base_pos", "base_quat", "base_lin_vel", "base_ang_vel", "joint_pos", "joint_vel")


def warp(scene, n, **kw) -> WarpBatch:
    return WarpBatch(scene, n, device=DEVICE, **kw)


def settled_state(scene, n, steps=50):
    """Each env's state after standing ``steps`` control steps in MuJoCo C (as reset kwargs).
    From rest the wheels start exactly on the ground, where float32 and float64 disagree
    on which wheels touch at the first step; a settled robot is in firm contact."""
    with MujocoBatch(scene, n) as mj:
        mj.set_terrain_params(None, friction=FRICTIONS[:n])
        for _ in range(steps):
            s = mj.step(mj.references.copy())
    return {f: getattr(s, f) for f in BATCH_STATE_ARRAYS}


def reset_kwargs(state):
    return {f: state[f] for f in BATCH_STATE_ARRAYS}


@pytest.fixture(scope="module")
def fs_scene():
    return Scene(load_robot("robosimian"))


@pytest.fixture(scope="module")
def fs_warp(fs_scene):
    """Three worlds of the full robot on flat ground, shared by the tests that reset it."""
    with warp(fs_scene, 3) as b:
        yield b


@pytest.fixture(scope="module")
def terrain():
    return sinusoid_heightfield(0.1, seed=3)


@pytest.fixture(scope="module")
def ss_rough(terrain):
    """Three worlds of the simple system on the sinusoid."""
    with warp(Scene(load_robot("simple"), terrain=terrain), 3) as b:
        yield b


# -- the scene ----------------------------------------------------------------
def test_scene_is_accepted_and_make_backend_builds_warp(fs_warp, fs_scene):
    assert fs_warp.name == "warp"
    m = fs_warp.model
    assert (fs_warp.m.nq, fs_warp.m.nv, fs_warp.m.nu) == (m.nq, m.nv, m.nu)
    assert fs_warp.d.nworld == 3
    s = fs_warp.state()
    assert s.joint_pos.shape == (3, len(fs_scene.robot.joint_names)) and s.joint_pos.dtype == np.float64
    with make_backend("warp", Scene(load_robot("simple")), 2, device=DEVICE) as b:
        assert isinstance(b, WarpBatch) and b.num_envs == 2


def test_bad_arguments_name_the_problem(fs_scene):
    with pytest.raises(SimulationError, match="on_overflow"):
        warp(fs_scene, 1, on_overflow="ignore")
    with pytest.raises(SimulationError, match="njmax"):
        warp(fs_scene, 1, njmax=0)
    with pytest.raises(SimulationError, match="device"):
        WarpBatch(fs_scene, 1, device="cuda:7")


# -- flat ground: state by state against MuJoCo C ------------------------------
def test_flat_ground_matches_mujoco(fs_warp, fs_scene):
    """200 physics steps from a settled stance, each world with its own friction, servo
    references slewing to targets up to 0.02 rad away: positions within 1e-5 of MuJoCo C,
    velocities within 1e-3 (float32 against float64; larger servo moves grow the gap:
    0.05 rad gives 1.6e-5 rad in the joints)."""
    start = settled_state(fs_scene, 3)
    rng = np.random.default_rng(0)
    with MujocoBatch(fs_scene, 3) as mj:
        worst = {f: 0.0 for f in BATCH_STATE_ARRAYS}
        for b in (fs_warp, mj):
            b.set_terrain_params(None, friction=FRICTIONS)
            b.reset(None, **reset_kwargs(start))
        targets = mj.references + rng.uniform(-0.02, 0.02, size=mj.references.shape)
        for _ in range(20):
            sw, sm = fs_warp.step(targets), mj.step(targets)
            for f in worst:
                worst[f] = max(worst[f], float(np.abs(getattr(sw, f) - getattr(sm, f)).max()))
            for f in ("torso_contact", "nonskate_contact", "self_contact"):
                assert np.array_equal(getattr(sw, f), getattr(sm, f)), f
    for f in ("base_pos", "base_quat", "joint_pos"):
        assert worst[f] < 1e-5, worst
    for f in ("base_lin_vel", "base_ang_vel", "joint_vel"):
        assert worst[f] < 1e-3, worst


def test_captured_graph_equals_plain_launches(fs_scene):
    start = settled_state(fs_scene, 2)
    targets = None
    out = []
    for use_graph in (True, False):
        with warp(fs_scene, 2, use_graph=use_graph) as b:
            b.reset(None, **reset_kwargs(start))
            targets = b.references + 0.03 if targets is None else targets
            states = [b.step(targets) for _ in range(5)]
            assert (b._graph is not None) == use_graph
        out.append(states)
    for sg, sp in zip(*out):
        for f in BATCH_STATE_ARRAYS:
            np.testing.assert_allclose(getattr(sg, f), getattr(sp, f), atol=1e-6, err_msg=f)


def test_contact_flags_match_mujoco_when_the_torso_hits(fs_warp, fs_scene):
    """World 1 starts with the torso just above the ground, tilted: its torso and
    non-skate flags rise, the other worlds' stay down, as in MuJoCo C."""
    n = 3
    pos = np.tile([0.0, 0.0, fs_scene.robot.standing_height], (n, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    pos[1, 2] = 0.15
    quat[1] = [math.cos(0.3), math.sin(0.3), 0.0, 0.0]
    seen = {}
    with MujocoBatch(fs_scene, n) as mj:
        for b in (fs_warp, mj):
            b.set_terrain_params(None, friction=1.0)
            b.reset(None, base_pos=pos, base_quat=quat)
        for b in (fs_warp, mj):
            flags = np.zeros((2, n), dtype=bool)
            for _ in range(5):
                s = b.step(b.references.copy())
                flags |= np.stack([s.torso_contact, s.nonskate_contact])
            seen[b.name] = flags
    assert seen["warp"][:, 1].all() and not seen["warp"][:, [0, 2]].any()
    assert np.array_equal(seen["warp"], seen["mujoco"])


def test_subset_reset_leaves_other_worlds_alone(fs_warp, fs_scene):
    start = settled_state(fs_scene, 3)
    targets = None
    runs = []
    for reset_world_1 in (False, True):
        fs_warp.set_terrain_params(None, friction=FRICTIONS)
        fs_warp.reset(None, **reset_kwargs(start))
        targets = fs_warp.references + 0.04 if targets is None else targets
        for k in range(6):
            s = fs_warp.step(targets)
            if k == 2 and reset_world_1:
                fs_warp.reset([1])
                fresh = fs_warp.state()
                want = fs_warp.default_reset_state(1)
                np.testing.assert_allclose(fresh.base_pos[1], want[0][0], atol=1e-7)
                np.testing.assert_allclose(fresh.joint_pos[1], want[2][0], atol=1e-6)
                assert np.abs(fresh.joint_vel[1]).max() == 0.0
                np.testing.assert_allclose(fs_warp.references[1], want[2][0][fs_warp.actuated_index])
        runs.append(s)
    for f in BATCH_STATE_ARRAYS:
        np.testing.assert_allclose(getattr(runs[1], f)[[0, 2]], getattr(runs[0], f)[[0, 2]], atol=1e-6, err_msg=f)
        assert np.abs(getattr(runs[1], f)[1] - getattr(runs[0], f)[1]).max() > 1e-4


# -- overflow ---------------------------------------------------------------
def test_constraint_overflow_marks_that_world_diverged_or_raises(fs_scene):
    """World 1 lies on its side (many contacts): over njmax, it alone reads as diverged
    (non-finite) until reset; with on_overflow='raise' the error names njmax."""
    n = 3
    pos = np.tile([0.0, 0.0, fs_scene.robot.standing_height], (n, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    pos[1, 2], quat[1] = 0.3, [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    with warp(fs_scene, n, njmax=40, use_graph=False) as b:
        b.reset(None, base_pos=pos, base_quat=quat)
        hit = np.zeros(n, dtype=bool)
        for _ in range(10):
            s = b.step(b.references.copy())
            hit |= ~np.isfinite(s.base_lin_vel).all(axis=1)
        assert hit.tolist() == [False, True, False]
        assert b.overflow_count >= 1
        b.reset([1])
        assert np.isfinite(b.state().base_lin_vel).all()
    with warp(fs_scene, n, njmax=40, on_overflow="raise", use_graph=False) as b:
        b.reset(None, base_pos=pos, base_quat=quat)
        with pytest.raises(SimulationError, match=r"njmax=40"):
            for _ in range(10):
                b.step(b.references.copy())


def test_pooled_contact_overflow_raises_naming_nconmax(fs_scene):
    with warp(fs_scene, 2, nconmax=1, use_graph=False) as b:
        with pytest.raises(SimulationError, match=r"nconmax=1"):
            b.step(b.references.copy())


def test_env_resets_and_counts_an_overflowed_world(fs_scene):
    """The env's divergence guard turns an overflowed world into a counted reset."""
    from skatesim.backends.options import WarpLimits
    from skatesim.envs.batch import SkateBatchEnv
    from skatesim.envs.config import EnvConfig

    env = SkateBatchEnv(EnvConfig(system="fs-cs", backend="warp", device=DEVICE, num_envs=2,
                                  warp=WarpLimits(njmax=40)))
    try:
        assert env.sim.njmax == 40
        q = np.tile(env.robot.default_joint_vector(), (2, 1))
        env.sim.reset(None, base_pos=[[0, 0, 0.3], [0, 0, env.robot.standing_height]],
                      base_quat=[[math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0], [1, 0, 0, 0]], joint_pos=q)
        diverged = np.zeros(2, dtype=bool)
        for _ in range(5):
            _, _, _, _, info = env.step(np.zeros((2, env.num_actions)))
            diverged |= info["diverged"]
        assert diverged.tolist() == [True, False]
        assert env.divergence_count >= 1
        assert np.isfinite(env.state.base_lin_vel).all()  # reset after the overflow
    finally:
        env.close()


# -- per-world terrain parameters ----------------------------------------------
def test_shift_and_amplitude_take_effect_in_their_world(ss_rough, terrain):
    """Per-world rays see each world's own shift and amplitude, within the grid's bound."""
    shifts = np.array([[0.0, 0.0], [0.7, -0.4], [-0.5, 0.9]])
    scales = np.array([1.0, 0.5, 2.0])
    ss_rough.set_terrain_params(None, shift=shifts, amplitude_scale=scales)
    rng = np.random.default_rng(1)
    xy = np.column_stack([rng.uniform(1.5, 6.0, 60), rng.uniform(-4.0, 4.0, 60)])
    for i in range(3):
        h = ss_rough.ray_heights(i, xy)
        assert np.isfinite(h).all()
        err = np.abs(h - analytic_height(terrain, xy[:, 0], xy[:, 1], shift=shifts[i], amplitude_scale=scales[i]))
        assert err.max() < interpolation_bound(terrain, scales[i]) + 1e-5, (i, err.max())
        for j in set(range(3)) - {i}:  # and not another world's terrain
            other = analytic_height(terrain, xy[:, 0], xy[:, 1], shift=shifts[j], amplitude_scale=scales[j])
            assert np.abs(h - other).max() > 0.05


def test_amplitude_slots_are_reused_and_quantised_when_full(terrain):
    with warp(Scene(load_robot("simple"), terrain=terrain), 3, amplitude_slots=2, use_graph=False) as b:
        b.set_terrain_params(None, amplitude_scale=[0.5, 0.5, 1.5])
        assert sorted(b._slot_scale.tolist()) == [0.5, 1.5]
        b.set_terrain_params([1], amplitude_scale=1.4)  # no free slot: nearest (1.5)
        assert b.amplitude_scale.tolist() == [0.5, 1.5, 1.5]
        xy = np.array([[3.0, 1.0], [4.0, -2.0]])
        want = analytic_height(terrain, xy[:, 0], xy[:, 1], amplitude_scale=1.5)
        assert np.abs(b.ray_heights(1, xy) - want).max() < interpolation_bound(terrain, 1.5) + 1e-5


def test_ball_rests_on_its_own_worlds_terrain(terrain):
    """A ball dropped in each world settles on that world's (shifted, scaled) surface,
    including a world three times as tall as compiled (its bounding box grows with it)."""
    ball = free_ball()
    r = ball.standing_height
    shifts = np.array([[0.0, 0.0], [1.3, 0.2], [0.0, 0.0]])
    scales = np.array([1.0, 0.3, 3.0])
    xy = np.array([7.3, 0.1])  # a crest: world 2's top is 0.4 m above the compiled field's
    with warp(Scene(ball, terrain=terrain, decimation=10), 3) as b:
        b.set_terrain_params(None, shift=shifts, amplitude_scale=scales, friction=1.0)
        ground = np.array([analytic_height(terrain, xy[0], xy[1], shift=shifts[i], amplitude_scale=scales[i])
                           for i in range(3)])
        b.reset(None, base_pos=np.column_stack([np.tile(xy, (3, 1)), ground + r + 0.3]))
        for _ in range(60):
            s = b.step(np.zeros((3, 0)))
    moved = np.linalg.norm(s.base_pos[:, :2] - xy, axis=1)
    ground_now = np.array([analytic_height(terrain, s.base_pos[i, 0], s.base_pos[i, 1], shift=shifts[i],
                                           amplitude_scale=scales[i]) for i in range(3)])
    # resting within a few mm of the surface below it (the slope moves it a little sideways)
    assert np.all(s.base_pos[:, 2] - r > ground_now - 0.02) and np.all(s.base_pos[:, 2] - r < ground_now + 0.06)
    assert moved.max() < 1.0 and np.abs(s.base_lin_vel).max() < 1.0


def test_friction_takes_effect_in_its_world():
    """A wheel on a 25 degree slope: slipping where mu is low, rolling where it is high,
    each world as MuJoCo C with the same friction."""
    from skatesim.robots.probes import free_wheel

    slope, g = math.radians(25), 9.81
    scene = Scene(free_wheel(), gravity=(g * math.sin(slope), 0.0, -g * math.cos(slope)), decimation=5)
    mus = [0.9, 0.02, 0.3]
    x = {}
    for cls in (WarpBatch, MujocoBatch):
        with (warp(scene, 3) if cls is WarpBatch else cls(scene, 3)) as b:
            b.set_terrain_params(None, friction=mus)
            b.reset(None)
            for _ in range(50):
                s = b.step(np.zeros((3, 0)))
            x[cls.name] = s.base_pos[:, 0].copy()
    np.testing.assert_allclose(x["warp"], x["mujoco"], rtol=0.01)
    assert x["warp"][1] > 1.2 * x["warp"][0]  # the slippery world slides farther


# -- the analytic checks of test_crossengine, on warp ---------------------------
@pytest.mark.parametrize("robot_name", ["simple", "robosimian"])
def test_mass_properties_match_description(robot_name):
    from skatesim.crosscheck import mass_error

    assert mass_error("warp", robot_name) < 1e-6  # float32 model arrays


def test_free_fall_and_slope_match_analytic():
    from skatesim.crosscheck import free_fall_error, slope_acceleration

    assert free_fall_error("warp") < 0.01
    a, ref = slope_acceleration("warp")
    assert a == pytest.approx(ref, rel=0.01)


def test_forward_kinematics_matches_description(fs_warp):
    from skatesim.kinematics import ForwardKinematics

    robot = fs_warp.scene.robot
    fk = ForwardKinematics(robot)
    rng = np.random.default_rng(2)
    lo = np.array([j.range[0] if j.range else -math.pi for j in robot.joints])
    hi = np.array([j.range[1] if j.range else math.pi for j in robot.joints])
    q = lo + (hi - lo) * rng.random((3, len(lo)))
    fs_warp.reset(None, base_pos=np.tile([0.0, 0.0, 3.0], (3, 1)), joint_pos=q)
    sites = [s.name for b in robot.bodies for s in b.sites]
    for i in range(3):
        for name, (R, x) in zip(sites, fs_warp.site_poses(i, sites)):
            Rf, xf = fk.site(q[i], name)
            assert np.abs(x - (xf + [0.0, 0.0, 3.0])).max() < 1e-5, name
            assert np.abs(R - Rf).max() < 1e-5, name


def test_terrain_rays_match_formula():
    from skatesim.crosscheck import terrain_errors

    t = terrain_errors(n=60, engines=("mujoco", "warp"))
    assert t["warp"] < t["bound_m"] + 1e-5
    assert t["between_engines_m"] < 1e-4


# -- the sinusoid: statistics against MuJoCo C -----------------------------------
@pytest.mark.slow
def test_openloop_gait_on_sinusoid_agrees_with_mujoco(ss_rough):
    """The open-loop gait on ss for 6 s over the sinusoid in three shifted worlds: each
    world's forward distance within 5 % of MuJoCo C's, and the same fall/no-fall outcome.
    (Height-field contacts differ, so trajectories are not compared point by point.)"""
    from skatesim.gait import OpenLoopGait
    from skatesim.openloop import skate_targets
    from skatesim.tasks import fallen

    gait = OpenLoopGait()
    shifts = np.array([[0.0, 0.0], [0.6, 0.3], [-0.8, 0.5]])
    robot = ss_rough.scene.robot
    out = {}
    with MujocoBatch(ss_rough.scene, 3) as mj:
        for b in (ss_rough, mj):
            b.set_terrain_params(None, shift=shifts, amplitude_scale=1.0, friction=1.0)
            start_z = settle_height(b, robot)
            b.reset(None, base_pos=np.column_stack([np.zeros((3, 2)), start_z]))
            x0 = b.state().base_pos[:, 0].copy()
            fell = np.zeros(3, dtype=bool)
            t = 0.0
            for _ in range(300):
                t += b.scene.control_dt
                s = b.step(skate_targets("ss", robot, np.repeat(gait.offsets(t)[None], 3, axis=0)))
                fell |= fallen(s.torso_contact, s.base_quat)
            out[b.name] = (s.base_pos[:, 0] - x0, fell)
    dist_w, fell_w = out["warp"]
    dist_m, fell_m = out["mujoco"]
    print(f"open-loop ss on the sinusoid, 6 s: warp {dist_w.round(3)} m, mujoco {dist_m.round(3)} m")
    assert np.array_equal(fell_w, fell_m)
    assert dist_m.min() > 1.0  # it skates
    np.testing.assert_allclose(dist_w, dist_m, rtol=0.05)


def settle_height(b, robot):
    """Base height putting the highest wheel 1 cm above each world's terrain (as the env's spawn)."""
    from skatesim.kinematics import ForwardKinematics

    xy = ForwardKinematics(robot).skate_states(robot.default_joint_vector())[:, :2]
    h = np.array([b.ray_heights(i, xy).max() for i in range(b.num_envs)])
    return h + robot.standing_height + 0.01


# -- end to end ------------------------------------------------------------------
def test_train_on_warp_cpu_end_to_end(tmp_path):
    from skatesim.cli import main

    out = tmp_path / "run"
    assert main(["train", "--backend", "warp", "--device", "cpu", "--num-envs", "4", "--steps-per-env", "8",
                 "--steps", "64", "--quiet", "--out", str(out)]) == 0
    assert (out / "checkpoints" / "latest.json").is_file()
    config = (out / "config.yaml").read_text()
    assert "backend: warp" in config and "device: cpu" in config and "steps_per_update: 32" in config
    rows = (out / "progress.csv").read_text().splitlines()
    assert len(rows) == 3  # header + 2 updates of 4 envs x 8 steps


def test_device_flag_is_for_warp_only(capsys):
    from skatesim.cli import main

    with pytest.raises(SystemExit) as e:
        main(["train", "--backend", "mujoco", "--device", "cpu", "--out", "/nonexistent/never-written"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "device" in err[0] and "warp" in err[0]
