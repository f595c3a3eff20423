"""A policy in closed loop on a system, optionally on another robot of the same kinematics.

The factor study of issue 49 runs the ss policy on variants of the simple system (one
servo or mass factor changed at a time) and on the full robot. A variant differs from its
system's robot in dynamics only (gains, limits, masses), never in joints, sites or their
geometry, so the env's observation, action lattice and IK stay valid: ``run_policy`` builds
the system's env and swaps in a backend compiled from the variant (checked to have the same
kinematics), until systems name robot variants themselves.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from skatesim import validation as v
from skatesim.backends.engines import make_backend
from skatesim.description import Robot, Scene
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.ik import make_ik
from skatesim.ik.slew import TaskSpaceSlew
from skatesim.kinematics import ForwardKinematics


@dataclass(frozen=True)
class PolicyRun:
    """One closed-loop episode: return, mean forward speed, whether it fell, and the skate
    references the policy asked for (T, 4, 4)."""
    system: str
    robot: str
    backend: str
    steps: int
    episode_return: float
    mean_vx: float
    fell: bool
    offsets: np.ndarray
    slewed: np.ndarray | None = None  # (T, 4, 4) the offsets the task-space slew passed on, if any


def same_kinematics(a: Robot, b: Robot) -> bool:
    """True if ``a`` and ``b`` have the same joints, actuated joints and skate sites, and
    their skate states agree at the default pose."""
    if (a.joint_names, a.actuated_joint_names, a.skate_sites) != (b.joint_names, b.actuated_joint_names,
                                                                  b.skate_sites):
        return False
    sa = ForwardKinematics(a).skate_states(a.default_joint_vector())
    sb = ForwardKinematics(b).skate_states(b.default_joint_vector())
    return bool(np.allclose(sa, sb, atol=1e-12))


def _swap_robot(env: SkateBatchEnv, robot: Robot) -> None:
    if not same_kinematics(env.robot, robot):
        v.fail("run_policy", "robot", robot.name, f"has other kinematics than system '{env.cfg.system}''s "
               f"robot '{env.robot.name}'")
    env.sim.close()
    env.scene = Scene(robot, terrain=env.terrain, dt=env.cfg.dt, decimation=env.cfg.decimation)
    env.sim = make_backend(env.cfg.backend, env.scene, env.num_envs)
    env.robot = robot


def _slew_for(env: SkateBatchEnv, limbs: Robot | None) -> TaskSpaceSlew:
    """The slew on the env's own IK (fs-cs) or, for the simple system, on ``limbs``' IK."""
    robot = env.robot if env.actions.ik is not None else limbs
    if robot is None:
        v.fail("run_policy", "task_space_slew", True, f"needs a system with IK, not '{env.cfg.system}', "
               "or slew_limbs (the hinge-limbed robot whose joint rates bound the slew)")
    vmax = min(a.velocity_limit for a in robot.actuators)
    # slewed references leave the lattice, so a live solver (the table's values on the lattice)
    return TaskSpaceSlew(make_ik(robot, "function", box=env.actions.box), env.control_dt, vmax)


def _slewed_targets(env: SkateBatchEnv, slew: TaskSpaceSlew) -> np.ndarray:
    offsets = slew(np.array(env.actions.offsets[:1], dtype=float))
    if env.actions.ik is None:  # the simple system's servo targets are the offsets themselves
        return offsets.reshape(1, -1)
    return slew.targets()


def run_policy(act: Callable[[np.ndarray], np.ndarray], cfg: EnvConfig, robot: Robot | None = None,
               steps: int | None = None, task_space_slew: bool = False,
               slew_limbs: Robot | None = None) -> PolicyRun:
    """One episode of ``act`` (observations (1, num_obs) -> actions) on ``cfg``'s system, one
    env, seed ``cfg.seed``; ``robot`` replaces the system's robot (same kinematics only). With
    ``task_space_slew`` (fs-cs) the lattice references pass through :class:`TaskSpaceSlew` at
    the joints' speed rating before the IK (the factor study's candidate fix); on ss the slew
    runs on ``slew_limbs``' IK (the full robot), so the slides get the limbs' joint-rate budget."""
    steps = v.integer("run_policy", "steps", steps if steps is not None else cfg.episode_length, minimum=1)
    env = SkateBatchEnv(cfg.replace(num_envs=1), auto_reset=False)
    try:
        if robot is not None:
            _swap_robot(env, robot)
        obs = env.reset()
        slew = _slew_for(env, slew_limbs) if task_space_slew else None
        x0 = float(env.state.base_pos[0, 0])
        total, fell, offsets, slewed, k, end = 0.0, False, [], [], 0, None
        for k in range(1, steps + 1):
            if slew is None:
                obs, reward, term, trunc, info = env.step(act(obs))
            else:
                env.actions.apply(act(obs))  # moves the lattice references; targets come from the slew
                obs, reward, term, trunc, info = env.step_targets(_slewed_targets(env, slew))
                slewed.append(slew.offsets[0].copy())
            total += float(reward[0])
            if env.cfg.system_spec.skate_space:
                offsets.append(np.array(env.actions.offsets[0], dtype=float))
            if bool(term[0]) or bool(trunc[0]):
                fell = bool(info["fell"][0] or info["diverged"][0])
                end = float(info["episodes"]["end_pos"][0, 0])  # before a diverged env's reset
                break
        x1 = float(env.state.base_pos[0, 0]) if end is None else end
        return PolicyRun(cfg.system, env.robot.name, cfg.backend, k, total, (x1 - x0) / (k * env.control_dt), fell,
                         np.array(offsets), np.array(slewed) if slew is not None else None)
    finally:
        env.close()
