"""EnvConfig.reference_slew: fs-cs with its skate references slewed in task space before the IK
(skatesim/ik/slew.py), against the backends' per-joint slew, in MuJoCo; numpy and torch agree."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from skatesim.arrays import torch_namespace
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.ik import make_ik, skate_states_from_joints
from skatesim.ik.slew import SLEW_TOLERANCE, TaskSpaceSlew
from skatesim.robots import load_robot
from skatesim.systems.base import skate_box

STEPS_UP, STEPS_HOLD = 10, 10  # skate fr's y pushed out 10 control steps (0.1 m), then held


def _y_step_yaw_errors(reference_slew: str) -> tuple[float, float]:
    """Largest |yaw - nominal| (rad, body frame) of skate fr while only its y reference moves (the
    ramp asks each step for more than its joints' speed allows): of the servo references the
    backend holds after its own slew, and of the simulated joints."""
    cfg = EnvConfig(system="fs-cs", backend="mujoco", num_envs=1, ik_mode="function", init_joint_noise=0.0,
                    init_velocity_noise=0.0, reference_slew=reference_slew)
    env = SkateBatchEnv(cfg, auto_reset=False)
    try:
        env.reset()
        phi0 = float(env.skate_states(env.state)[0][0, 0, 3])
        push = np.zeros((1, env.num_actions), dtype=np.int8)
        push[0, 0] = 1  # skate fr, its first moving axis: y
        held = sim = 0.0
        for k in range(STEPS_UP + STEPS_HOLD):
            env.step(push if k < STEPS_UP else np.zeros_like(push))
            refs = skate_states_from_joints(env.robot, np.array(env.sim.references))
            held = max(held, abs(float(refs[0, 0, 3]) - phi0))
            sim = max(sim, abs(float(env.skate_states(env.state)[0][0, 0, 3]) - phi0))
        assert float(env.actions.offsets[0, 0, 1]) == pytest.approx(0.1)
        return held, sim
    finally:
        env.close()


def test_a_y_step_keeps_the_skates_yaw_with_the_task_slew_and_not_with_the_joint_slew():
    (task_refs, task_sim), (joint_refs, joint_sim) = _y_step_yaw_errors("task"), _y_step_yaw_errors("joint")
    assert task_refs < 1e-3, f"task slew: the held references turn the skate by {task_refs:.4f} rad"
    assert joint_refs > 0.01, f"joint slew: the held references turn the skate by only {joint_refs:.4f} rad"
    assert task_sim < joint_sim, f"simulated yaw: task slew {task_sim:.4f} rad, joint slew {joint_sim:.4f} rad"


def _slew(n: int, xp=None) -> TaskSpaceSlew:
    robot = load_robot("robosimian")
    ik = make_ik(robot, "function", box=skate_box(EnvConfig(system="fs-cs")))
    vmax = min(a.velocity_limit for a in robot.actuators)
    return TaskSpaceSlew(ik, 0.02, vmax, n) if xp is None else TaskSpaceSlew(ik, 0.02, vmax, n, xp)


def _wants(n: int, steps: int) -> np.ndarray:
    """Skate references jumping about the straight task's box (y within 0.1 m, yaw within 0.3 rad)."""
    rng = np.random.default_rng(3)
    w = np.zeros((steps, n, 4, 4))
    w[..., 1] = rng.uniform(-0.1, 0.1, (steps, n, 4))
    w[..., 3] = rng.uniform(-0.3, 0.3, (steps, n, 4))
    return w


def test_each_joint_moves_at_most_its_budget_and_each_skate_keeps_the_direction_asked():
    slew = _slew(2)
    for want in _wants(2, 8):
        before_q, before = slew.q.copy(), slew.offsets.copy()
        step = slew(want)
        assert np.max(np.abs(slew.q - before_q)) <= slew.budget * (1 + SLEW_TOLERANCE)
        moved, asked = step - before, want - before
        # the step is a non-negative fraction (at most 1) of the way asked, the same for every axis
        frac = np.einsum("nsk,nsk->ns", moved, asked) / np.einsum("nsk,nsk->ns", asked, asked)
        assert np.all((frac >= 0) & (frac <= 1 + 1e-12))
        np.testing.assert_allclose(moved, frac[..., None] * asked, atol=1e-12)
    assert np.any(frac < 0.5)  # the jumps are too big for one step: the slew did bind


def test_reset_puts_the_envs_back_at_the_nominal_references():
    slew = _slew(3)
    slew(_wants(3, 1)[0])
    q_after = slew.q.copy()
    slew.reset(np.array([1]))
    assert np.all(slew.offsets[1] == 0) and np.all(slew.offsets[[0, 2]][..., [1, 3]] != 0)  # y, yaw moved
    np.testing.assert_allclose(slew.q[1], _slew(1).q[0], atol=1e-12)
    np.testing.assert_array_equal(slew.q[[0, 2]], q_after[[0, 2]])


def test_numpy_and_torch_slews_agree():
    a, b = _slew(2), _slew(2, torch_namespace("cpu"))
    for want in _wants(2, 5):
        out_a, out_b = a(want), b(torch.as_tensor(want))
        assert isinstance(out_b, torch.Tensor)
        np.testing.assert_allclose(out_b.numpy(), out_a, atol=1e-9)
    np.testing.assert_allclose(b.targets().numpy(), a.targets(), atol=1e-9)


def test_the_torch_core_runs_the_task_slew_as_numpy_does():
    cfg = EnvConfig(system="fs-cs", num_envs=2, ik_mode="function", reference_slew="task")
    outs = []
    for arrays in ("numpy", "torch"):
        env = SkateBatchEnv(cfg, auto_reset=False, arrays=arrays)
        try:
            env.reset()
            push = np.zeros((2, env.num_actions), dtype=np.int8)
            push[:, 0], push[1, 1] = 1, -1
            for _ in range(3):
                env.step(push if arrays == "numpy" else env.xp.asarray(push))
            outs.append(np.array(env.xp.host(env.actions.targets())))
        finally:
            env.close()
    np.testing.assert_allclose(outs[1], outs[0], atol=1e-9)


@pytest.mark.parametrize("system", ["ss", "fs-js"])
def test_the_task_slew_is_refused_for_a_system_without_ik(system):
    with pytest.raises(ValueError, match=f"reference_slew' = 'task' needs a system with IK .*'{system}'"):
        EnvConfig(system=system, reference_slew="task")
