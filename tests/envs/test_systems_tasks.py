"""Systems and tasks own their behaviour: a System gives its robot, action space, observation
layout, extra termination and whether it needs IK; a Task its reward, success and task
observation; configs type their names with Literal and build engine options per engine."""
from __future__ import annotations

import typing

import numpy as np
import pytest

from skatesim.action_spaces import JointActions, SkateActions
from skatesim.backends.servo import BatchState
from skatesim.backends.options import MujocoOptions, PyBulletOptions, WarpLimits, WarpOptions
from skatesim.envs import config as config_module
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.envs.observations import ObservationLayout
from skatesim.robots import load_robot
from skatesim.systems import IK_MODES, REGISTRY, ROBOT_OF_SYSTEM, SYSTEMS, System, check_system, get_system
from skatesim.tasks import TASKS, SkateToGoal, Task, task_type


def _env(system, task="skate-straight", **kw):
    return SkateBatchEnv(EnvConfig.for_task(task, system=system, num_envs=2, num_threads=1, **kw))


def test_the_registry_keeps_the_old_names_importable():
    assert SYSTEMS == ("ss", "fs-cs", "fs-js", "ss-derived") == tuple(REGISTRY)
    assert ROBOT_OF_SYSTEM == {"ss": "simple", "fs-cs": "robosimian", "fs-js": "robosimian",
                               "ss-derived": "simple-derived"}
    assert IK_MODES == ("function", "table", "cache")
    assert all(isinstance(s, System) for s in REGISTRY.values())
    with pytest.raises(ValueError, match=r"unknown system 'fs'; choose one of \('ss', 'fs-cs', 'fs-js', 'ss-derived'\)"):
        get_system("fs")
    assert check_system("ss") == "ss"


@pytest.mark.parametrize("name", SYSTEMS)
def test_each_system_gives_its_robot_actions_layout_and_ik(name):
    system = get_system(name)
    env = _env(name)
    assert env.system is system and env.robot.name == system.robot
    want_actions = JointActions if name == "fs-js" else SkateActions
    assert isinstance(env.actions, want_actions)
    assert (getattr(env.actions, "ik", None) is not None) == system.needs_ik
    layout = ObservationLayout.of(system, env.robot)
    assert env.layout == ObservationLayout.for_system(name, env.robot)
    assert env.num_obs == layout.size == env.observe().shape[1]
    env.close()


def test_ss_and_fs_cs_share_one_observation_layout_and_fs_js_observes_joints():
    simple, full = load_robot("simple"), load_robot("robosimian")
    assert ObservationLayout.for_system("ss", simple).names == ObservationLayout.for_system("fs-cs", full).names
    js = ObservationLayout.for_system("fs-js", full).names
    assert js[13] == f"q_{full.actuated_joint_names[0]}" and len(js) == 13 + 2 * len(full.actuated_joint_names)


def _state(n, self_contact, nonskate):
    z = np.zeros((n, 3))
    return BatchState(z, np.tile([1.0, 0, 0, 0], (n, 1)), z, z, np.zeros((n, 2)), np.zeros((n, 2)),
                      np.zeros(n, bool), np.array(nonskate), np.array(self_contact))


def test_only_fs_js_ends_on_self_or_non_skate_contact():
    s = _state(3, [True, False, False], [False, True, False])
    assert get_system("fs-js").terminated(s).tolist() == [True, True, False]
    assert get_system("ss").terminated(s) is None and get_system("fs-cs").terminated(s) is None


def test_the_gait_runs_only_in_skate_space():
    off = np.zeros((1, 4, 4))
    assert get_system("ss").skate_targets(load_robot("simple"), off).shape == (1, 16)
    with pytest.raises(ValueError, match="system 'fs-js' is not driven in skate space"):
        get_system("fs-js").skate_targets(load_robot("robosimian"), off)


@pytest.mark.parametrize("name", sorted(TASKS))
def test_each_task_keeps_the_protocol_and_says_whether_it_succeeds(name):
    cls = task_type(name)
    task = cls.from_settings(EnvConfig(task=name), 0.02, 0.5)
    assert isinstance(task, Task) and task.name == name
    pos = np.array([[4.9, 0.0, 0.5], [0.0, 0.0, 0.5]])
    quat = np.tile([1.0, 0, 0, 0], (2, 1))
    assert task.observe(pos, quat).shape == (2, len(task.obs_names))
    assert task.success(pos).tolist() == ([True, False] if cls.has_success else [False, False])
    assert task.reward(pos - [0.1, 0, 0], pos).shape == (2,)


def test_the_goal_task_takes_its_settings_from_the_config():
    cfg = EnvConfig(task="skate-to-goal", goal=(3.0, 1.0), success_radius=0.5, success_bonus=2.0)
    task = SkateToGoal.from_settings(cfg, 0.02, 0.47)
    assert (tuple(task.goal), task.success_radius, task.success_bonus, task.goal_z) == ((3.0, 1.0), 0.5, 2.0, 0.47)
    assert EnvConfig.for_task("skate-to-goal").friction_range == (0.5, 1.0)
    assert EnvConfig.for_task("skate-to-goal").terrain_amplitude == 0.1
    with pytest.raises(ValueError, match="needs a task with a success"):
        EnvConfig(task="skate-straight", success_bonus=1.0)


def test_config_names_are_literal_types_of_the_registries():
    hints = typing.get_type_hints(EnvConfig, vars(config_module))
    assert typing.get_args(hints["system"]) == SYSTEMS
    assert set(typing.get_args(hints["task"])) == set(TASKS)
    assert set(typing.get_args(hints["backend"])) == {"mujoco", "pybullet", "warp"}
    assert typing.get_args(hints["ik_mode"]) == IK_MODES


def test_a_config_builds_each_engine_its_own_options():
    assert EnvConfig(num_threads=2, num_workers=3).engine_options() == MujocoOptions(num_threads=2, workers=3)
    assert EnvConfig(backend="pybullet", num_workers=3, device="cpu").engine_options() == PyBulletOptions(workers=3)
    assert EnvConfig(backend="warp", device="cpu", warp=WarpLimits(nconmax=80, njmax=300)).engine_options() == \
        WarpOptions(device="cpu", nconmax=80, njmax=300)
    with pytest.raises(ValueError, match="must be 1 for backend 'warp'"):
        EnvConfig(backend="warp", num_workers=2)
