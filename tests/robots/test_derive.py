"""The simple system's variants, and the derivation of its servos from the full robot."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skatesim.analysis.closed_loop import run_policy, same_kinematics
from skatesim.envs.config import EnvConfig
from skatesim.ik import chain_kinematics
from skatesim.pretrained import manifest, robot_description_hash
from skatesim.robots import ROBOTS, load_robot
from skatesim.robots.derive import derived_simple_params, limb_at_skate, limb_jacobians, limb_mass_matrix


def test_simple_is_unchanged_for_the_shipped_ss_policies():
    m = manifest("straight_ss_mujoco_paper")
    assert robot_description_hash("ss") == m["expects"]["robot_description_sha256"]


def test_simple_stiff_is_simple_under_another_name():
    a, b = load_robot("simple"), load_robot("simple-stiff")
    assert b.name == "simple-stiff"
    assert dataclasses.replace(b, name="simple") == a


def test_every_registered_robot_loads():
    for name in ROBOTS:
        assert load_robot(name).name == name
    with pytest.raises(ValueError, match="unknown robot"):
        load_robot("simple-soft")


def test_jacobian_matches_the_chain_kinematics():
    full = load_robot("robosimian")
    kin = chain_kinematics(full)
    _, _, J = kin.jacobian(kin.nominal_q)
    for s, limb in enumerate(("fr", "rr", "rl", "fl")):
        np.testing.assert_allclose(limb_jacobians(full, limb)[0], J[s], atol=1e-7)


def test_mass_matrix_is_symmetric_positive_and_holds_the_armature():
    full = load_robot("robosimian")
    M = limb_mass_matrix(full, "fr")
    np.testing.assert_allclose(M, M.T, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    assert np.all(np.diag(M) >= 0.2)  # every limb joint carries 0.2 kg m^2 of armature


def test_stiffness_speed_and_force_follow_the_joint_servos():
    # J K^-1 J^T scales as 1 / kp, the speed as v_max, the force as tau_max
    full = load_robot("robosimian")
    base = limb_at_skate(full, "fr").axes["y"]
    scaled = dataclasses.replace(full, actuators=tuple(dataclasses.replace(
        a, kp=2 * a.kp, velocity_limit=3 * a.velocity_limit, torque_limit=0.5 * a.torque_limit) for a in full.actuators))
    got = limb_at_skate(scaled, "fr").axes["y"]
    assert got.stiffness == pytest.approx(2 * base.stiffness)
    assert got.speed == pytest.approx(3 * base.speed)
    assert got.force == pytest.approx(0.5 * base.force)
    assert got.reflected_mass == pytest.approx(base.reflected_mass)


def test_derived_simple_takes_its_servos_and_masses_from_the_full_robot():
    full = load_robot("robosimian")
    derived = load_robot("simple-derived")
    y = limb_at_skate(full, "fr").axes["y"]
    act = {a.joint: a for a in derived.actuators}
    assert act["fr_y"].kp == pytest.approx(y.stiffness, rel=1e-4)
    assert act["fr_y"].velocity_limit == pytest.approx(y.speed, rel=1e-4)
    assert act["fr_y"].torque_limit == pytest.approx(y.force, rel=1e-4)
    moved = sum(b.inertial.mass for b in derived.bodies if b.name.startswith("fr_"))
    assert moved == pytest.approx(y.reflected_mass, rel=1e-4)  # the mean over the limbs
    total = sum(b.inertial.mass for b in derived.bodies if b.inertial)
    assert total == pytest.approx(sum(b.inertial.mass for b in full.bodies if b.inertial), rel=1e-9)
    # a slower full robot makes a slower simple system
    slow = dataclasses.replace(full, actuators=tuple(dataclasses.replace(a, velocity_limit=0.5 * a.velocity_limit)
                                                     for a in full.actuators))
    assert derived_simple_params(slow).slides[1]["velocity_limit"] == pytest.approx(0.5 * y.speed, rel=1e-4)
    assert same_kinematics(load_robot("simple"), derived)
    assert not same_kinematics(load_robot("simple"), full)


def test_run_policy_refuses_a_robot_of_other_kinematics():
    cfg = EnvConfig(num_envs=1)
    with pytest.raises(ValueError, match="other kinematics"):
        run_policy(lambda obs: np.zeros((1, 8)), cfg, robot=load_robot("robosimian"), steps=2)
    run = run_policy(lambda obs: np.zeros((1, 8), dtype=np.int8), cfg, robot=load_robot("simple-derived"), steps=5)
    assert run.robot == "simple-derived" and run.steps == 5 and run.offsets.shape == (5, 4, 4)
