"""A policy in closed loop on a system, with the task-space joint-rate slew before the IK."""
from __future__ import annotations

import numpy as np
import pytest

from skatesim.analysis.closed_loop import run_policy
from skatesim.envs.config import EnvConfig


def _push_right(obs):
    # every skate: y up, phi up (8 actions: y and phi per skate)
    return np.ones((1, 8), dtype=np.int8)


def test_task_space_slew_leaves_the_policys_lattice_references_unchanged():
    cfg = EnvConfig(system="fs-cs", num_envs=1, init_joint_noise=0.0, init_velocity_noise=0.0)
    plain = run_policy(_push_right, cfg, steps=30)
    slewed = run_policy(_push_right, cfg, steps=30, task_space_slew=True)
    # the lattice references are the same (the slew acts after them) and end at the box edge
    np.testing.assert_allclose(plain.offsets, slewed.offsets)
    assert plain.offsets[-1, 0, 1] == pytest.approx(0.1)


def test_task_space_slew_needs_a_system_with_ik():
    with pytest.raises(ValueError, match="task_space_slew"):
        run_policy(_push_right, EnvConfig(num_envs=1), steps=2, task_space_slew=True)


def test_ss_with_the_full_robots_joint_rate_slew_lags_its_references():
    from skatesim.robots import load_robot

    cfg = EnvConfig(num_envs=1, init_joint_noise=0.0, init_velocity_noise=0.0)
    plain = run_policy(_push_right, cfg, steps=6)
    slewed = run_policy(_push_right, cfg, steps=6, task_space_slew=True, slew_limbs=load_robot("robosimian"))
    np.testing.assert_allclose(plain.offsets, slewed.offsets)  # the lattice is the policy's
    # a 0.01 m y step with a 0.01 rad phi step takes the limb's worst joint about 1.6 control
    # steps at 1 rad/s, so the slides get behind the lattice: 6 steps ask 0.06 m, they get ~0.04
    assert plain.slewed is None
    y = slewed.slewed[-1, :, 1]
    assert np.all(y < 0.06 * 0.8) and np.all(y > 0.06 / 2)
    # in the lattice's own direction: y and phi moved by the same fraction
    np.testing.assert_allclose(slewed.slewed[-1, :, 3], y, rtol=1e-9)
