"""The dynamics-mismatch knobs (total mass scale, servo gain scale), per environment, in
both engines, against the linear servo law: a servo holding the standing robot sags by
load / kp, so the steady joint error doubles with twice the mass, halves with twice the
gain, and is unchanged with both doubled."""
import numpy as np
import pytest

from skatesim.backends.base import SimulationError
from skatesim.backends.engines import make_backend
from skatesim.description import Scene
from skatesim.robots import load_robot


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_mass_and_gain_scales_move_the_steady_servo_error_as_load_over_kp(backend):
    robot = load_robot("robosimian")
    sim = make_backend(backend, Scene(robot), 4)
    sim.set_dynamics_params([1], mass_scale=2.0)
    sim.set_dynamics_params([2], gain_scale=2.0)
    sim.set_dynamics_params([3], mass_scale=2.0, gain_scale=2.0)
    sim.reset()
    target = np.tile(robot.default_joint_vector()[sim.actuated_index], (4, 1))
    for _ in range(100):  # 2 s: settled
        state = sim.step(target)
    assert np.abs(state.joint_vel).max() < 0.05  # at rest, so the error is the static sag
    sag = np.linalg.norm(target - state.joint_pos[:, sim.actuated_index], axis=1)
    ratio = sag / sag[0]
    assert sag[0] > 1e-3
    assert 1.8 < ratio[1] < 2.2, ratio  # twice the load
    assert 0.45 < ratio[2] < 0.6, ratio  # twice the stiffness
    assert abs(ratio[3] - 1.0) < 0.01, ratio  # both: the same sag
    sim.close()


def test_dynamics_knobs_reject_bad_values_and_leave_other_envs_alone():
    robot = load_robot("robosimian")
    sim = make_backend("mujoco", Scene(robot), 2)
    with pytest.raises(SimulationError, match="mass_scale must be positive"):
        sim.set_dynamics_params(mass_scale=0.0)
    with pytest.raises(SimulationError, match="gain_scale must be positive"):
        sim.set_dynamics_params(gain_scale=float("nan"))
    sim.set_dynamics_params([1], mass_scale=1.5, gain_scale=0.5)
    m0, m1 = sim.models
    assert np.array_equal(m0.body_mass, sim.model.body_mass)
    assert np.allclose(m1.body_mass, 1.5 * sim.model.body_mass)
    assert np.allclose(m1.actuator_gainprm[:, 0], 0.5 * sim.model.actuator_gainprm[:, 0])
