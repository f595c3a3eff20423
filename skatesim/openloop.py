"""Run the hand-designed open-loop gait on a system and report how far it went.

The gait lives in skate space; on ``ss`` the offsets are the slide/yaw servo
targets directly, on ``fs-cs`` they go through inverse kinematics to the 28
joints. Nothing here knows which engine runs it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skatesim.backends.engines import make_backend
from skatesim.description import Scene, Terrain
from skatesim.gait import OpenLoopGait
from skatesim.ik import make_ik
from skatesim.robots import load_robot
from skatesim.rotations import wrap_angle, yaw_of
from skatesim.systems import get_system
from skatesim.tasks import fallen


@dataclass
class OpenLoopResult:
    """How far the open-loop gait went, and (if recorded) its trajectory."""
    system: str
    backend: str
    steps: int
    seconds: float
    control_hz: float
    distance_x_m: float
    lateral_y_m: float
    heading_drift_rad: float
    mean_speed_mps: float
    fell: bool
    trajectory: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        """The result's figures without the trajectory."""
        d = dict(self.__dict__)
        d.pop("trajectory")
        return d


def skate_targets(system: str, robot, offsets: np.ndarray, ik=None) -> np.ndarray:
    """Servo targets for skate offsets (N, 4, 4) from the nominal pose (the system's own mapping)."""
    return get_system(system).skate_targets(robot, offsets, ik)


def run_openloop(system: str = "ss", backend: str = "mujoco", steps: int = 1000,
                 gait: OpenLoopGait | None = None, terrain: Terrain | None = None,
                 scene_kwargs: dict | None = None, record: bool = False) -> OpenLoopResult:
    """Run the open-loop gait for ``steps`` control steps on system 'ss' or 'fs-cs' and measure the motion."""
    spec = get_system(system)
    if not spec.skate_space:
        raise ValueError("the open-loop gait is defined in skate space: use system 'ss' or 'fs-cs'")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    gait = gait or OpenLoopGait()
    robot = load_robot(spec.robot)
    scene = Scene(robot, terrain=terrain or Terrain(), **(scene_kwargs or {}))
    ik = make_ik(robot, "function") if spec.needs_ik else None
    traj = {k: [] for k in ("t", "base_pos", "yaw", "skate_offsets")}
    with make_backend(backend, scene, 1) as sim:
        state = sim.state()
        yaw0 = float(yaw_of(state.base_quat)[0])
        start = state.base_pos[0].copy()
        fell = False
        t = 0.0
        for _ in range(steps):
            t += scene.control_dt
            offsets = gait.offsets(t)[None]
            state = sim.step(spec.skate_targets(robot, offsets, ik))
            fell = fell or bool(fallen(state.torso_contact, state.base_quat)[0])
            if record:
                traj["t"].append(t)
                traj["base_pos"].append(state.base_pos[0].copy())
                traj["yaw"].append(float(yaw_of(state.base_quat)[0]))
                traj["skate_offsets"].append(offsets[0])
            if not np.all(np.isfinite(state.base_pos)):
                fell = True
                break
        end = state.base_pos[0]
        drift = float(wrap_angle(float(yaw_of(state.base_quat)[0]) - yaw0))
    seconds = steps * scene.control_dt
    return OpenLoopResult(
        system=system, backend=backend, steps=steps, seconds=round(seconds, 6),
        control_hz=round(1.0 / scene.control_dt, 6),
        distance_x_m=float(end[0] - start[0]), lateral_y_m=float(end[1] - start[1]),
        heading_drift_rad=drift, mean_speed_mps=float((end[0] - start[0]) / seconds), fell=fell,
        trajectory={k: np.array(v) for k, v in traj.items()} if record else {},
    )


def plot_skates(result: OpenLoopResult, path: str, seconds: float = 15.0, title: str | None = None) -> None:
    """Skate y and phi offsets over the first ``seconds``, like the paper's Fig. 6."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.trajectory
    t = tr["t"]
    keep = t <= seconds
    names = ["1 front right", "2 rear right", "3 rear left", "4 front left"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for i, n in enumerate(names):
        axes[0].plot(t[keep], tr["skate_offsets"][keep, i, 1], label=f"skate {n}")
        axes[1].plot(t[keep], tr["skate_offsets"][keep, i, 3], label=f"skate {n}")
    axes[0].set_ylabel("y offset (m)")
    axes[1].set_ylabel("phi (rad)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    fig.suptitle(title or f"{result.system} on {result.backend}: {result.mean_speed_mps:.2f} m/s")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
