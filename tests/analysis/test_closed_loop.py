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
