"""The MuJoCo backend against independent figures: the reference model's
numbers and a settled stance (the wheel on a slope and the free fall, per engine,
are in test_crossengine.py)."""
import json

import numpy as np
import pytest

from skatesim.backends.mujoco_batch import MujocoBatch
from skatesim.description import Scene
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import load_robot


def test_robosimian_total_mass_matches_reference():
    robot = load_robot("robosimian")
    sim = MujocoBatch(Scene(robot), 1)
    total = sum(m for m, _ in sim.mass_properties().values())
    assert abs(total - 121.2) <= 0.2, total
    assert abs(float(sim.model.body_mass.sum()) - 121.2) <= 0.2


def test_nominal_pose_wheel_centres_match_reference():
    """Reference (computed from the public URDF): wheel centres at
    (+-0.463, +-0.743) m, 0.711 m below the torso origin, axles lateral."""
    robot = load_robot("robosimian")
    fk = ForwardKinematics(robot)
    bodies = fk.bodies(robot.default_joint_vector())
    for limb, (sx, sy) in zip(("fr", "rr", "rl", "fl"), ((1, -1), (-1, -1), (-1, 1), (1, 1))):
        R, p = bodies[f"{limb}_wheel"]
        assert np.allclose(p, (sx * 0.463, sy * 0.743, -0.711), atol=5e-3), (limb, p)
        axle = R[:, 2]  # the wheel hinge axis
        assert abs(abs(axle[1]) - 1.0) < 1e-6, (limb, axle)
    # the same in MuJoCo, through the compiled model
    sim = MujocoBatch(Scene(robot), 1)
    d = sim.data_for(0)
    base = d.xpos[sim.model.body("torso").id]
    for limb in ("fr", "rr", "rl", "fl"):
        rel = d.xpos[sim.model.body(f"{limb}_wheel").id] - base
        assert abs(abs(rel[0]) - 0.463) < 5e-3 and abs(abs(rel[1]) - 0.743) < 5e-3
        assert abs(rel[2] + 0.711) < 5e-3


@pytest.mark.parametrize("name", ["simple", "robosimian"])
def test_dropped_robot_settles_on_four_wheels(name, recwarn):
    robot = load_robot(name)
    sim = MujocoBatch(Scene(robot), 2)
    pos, quat, q = sim.default_reset_state(2)
    pos[:, 2] += 0.05
    sim.reset(None, base_pos=pos)
    hold = sim.references.copy()
    heights = []
    for _ in range(int(5.0 / sim.scene.control_dt) + 25):
        s = sim.step(hold)
        heights.append(s.base_pos[:, 2].copy())
        assert np.all(np.isfinite(s.joint_pos)) and np.all(np.isfinite(s.base_pos))
    heights = np.array(heights[25:])  # after the 0.5 s landing
    assert np.ptp(heights, axis=0).max() < 0.01, np.ptp(heights, axis=0)
    assert not s.torso_contact.any() and not s.nonskate_contact.any()
    # four wheels on the ground: each wheel centre one radius above it
    d = sim.data_for(0)
    for b in robot.skate_bodies:
        assert abs(d.xpos[sim.model.body(b).id][2] - 0.12) < 5e-3
    for i in range(sim.num_envs):
        assert sim.data_for(i).warning[0].number == 0  # no MuJoCo warnings (NaN, QACC, ...)
    assert not [w for w in recwarn.list if "mujoco" in str(w.message).lower()]


def test_subset_reset_leaves_other_envs():
    sim = MujocoBatch(Scene(load_robot("simple")), 3)
    targets = sim.references.copy()
    targets[:, 1] = 0.05
    for _ in range(20):
        s = sim.step(targets)
    before = s.joint_pos.copy()
    sim.reset([1])
    after = sim.state()
    assert np.allclose(after.joint_pos[[0, 2]], before[[0, 2]])
    assert np.allclose(after.joint_pos[1], sim.scene.robot.default_joint_vector())


def test_openloop_demo_moves_simple_system_forward(capsys):
    from skatesim.cli import main

    assert main(["openloop", "--system", "ss", "--backend", "mujoco", "--steps", "500", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("system", "backend", "steps", "seconds", "distance_x_m", "lateral_y_m",
                "heading_drift_rad", "fell"):
        assert key in out
    assert out["distance_x_m"] > 5.0, out
    assert not out["fell"]
    assert abs(out["heading_drift_rad"]) < 0.3
