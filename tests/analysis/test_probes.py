"""The wheel slip estimate against MuJoCo's own velocity of the wheels' lowest rim points."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from skatesim.analysis.probes import WheelKinematics, _horizontal
from skatesim.analysis.references import gait_references
from skatesim.backends.engines import make_backend
from skatesim.description import Scene
from skatesim.ik import make_ik, nominal_skate_states
from skatesim.robots import load_robot


@pytest.mark.parametrize("name", ("simple", "robosimian"))
def test_slip_matches_mujocos_rim_velocity_while_skating(name):
    robot = load_robot(name)
    wheels = WheelKinematics(robot)
    ik = make_ik(robot) if name == "robosimian" else None
    refs = gait_references(2.0)
    with make_backend("mujoco", Scene(robot), 1) as sim:
        for off in refs.offsets:
            s = sim.step(off.reshape(1, -1) if ik is None else ik.solve(nominal_skate_states(robot)[None] + off[None]))
        est = wheels.slip(s)[0]
        d, m = sim.data_for(0), sim.models[0]
        fk_frames = [p for p in sim.site_poses(0, robot.skate_sites)]
        vel = np.zeros(6)
        for k, body in enumerate(robot.skate_bodies):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body(body).id, vel, 0)
            rim = vel[3:] + np.cross(vel[:3], [0.0, 0.0, -wheels.radius[k]])
            R = fk_frames[k][0]
            want = (rim @ _horizontal(R[:, 0]), rim @ _horizontal(R[:, 1]))
            np.testing.assert_allclose(est[k], want, atol=2e-3)
    assert np.abs(s.base_lin_vel[0, 0]) > 0.3  # it was skating, so the rims were moving fast
