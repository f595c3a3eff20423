"""The hand-designed gait skates forward on both systems in both engines."""
import json

import pytest

from skatesim.cli import main
from skatesim.openloop import run_openloop


@pytest.mark.parametrize("system", ["ss", "fs-cs"])
def test_gait_skates_five_metres_in_one_episode_on_mujoco(system):
    r = run_openloop(system, "mujoco", 1000)
    assert r.distance_x_m >= 5.0, r.summary()
    assert not r.fell
    assert abs(r.heading_drift_rad) < 0.3


@pytest.mark.parametrize("system", ["ss", "fs-cs"])
def test_gait_moves_forward_on_pybullet(system):
    r = run_openloop(system, "pybullet", 500)
    assert r.distance_x_m >= 2.5 and not r.fell, r.summary()


def test_openloop_cli_plot_and_json(tmp_path, capsys):
    png = tmp_path / "gait.png"
    assert main(["openloop", "--system", "fs-cs", "--steps", "750", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["system"] == "fs-cs" and out["steps"] == 750 and out["seconds"] == pytest.approx(15.0)
    assert png.stat().st_size > 10_000


def test_openloop_rejects_joint_space(capsys):
    with pytest.raises(SystemExit) as e:
        main(["openloop", "--system", "fs-js"])
    assert e.value.code == 2
    assert "fs-js" in capsys.readouterr().err


def test_each_episode_records_the_closest_it_came_to_the_goal():
    """The closest approach is the minimum distance over every state of that episode (those the
    controller sees, then the end position), not the next episode's reset state."""
    import numpy as np

    from skatesim.envs.batch import SkateBatchEnv
    from skatesim.envs.config import EnvConfig
    from skatesim.train.evaluation.evaluate import gait_controller, run_episodes

    env = SkateBatchEnv(EnvConfig.for_task("skate-to-goal", num_envs=2, episode_length=80, goal=(0.6, 0.3)))
    gait, seen = gait_controller(), []

    def control(env, obs, t):
        seen.append(env.task.distance(env.state.base_pos))
        return gait(env, obs, t)
    episodes, _ = run_episodes(env, control)
    for i, e in enumerate(episodes):
        during = [d[i] for d in seen[1:e.length]]  # the states after steps 1 .. length - 1
        expected = min(during + [float(env.task.distance(np.array([e.end_position]))[0])])
        assert e.closest_goal_distance == pytest.approx(expected, abs=1e-12)
        assert e.closest_goal_distance < float(np.hypot(0.6, 0.3)) - 0.05  # the gait moved toward it
