"""Run a policy live in MuJoCo's interactive viewer (``mujoco.viewer.launch_passive``).

The chosen backend steps the physics; each control step's state is drawn in
MuJoCo's model of the scene (as ``play`` renders videos), at real time. Episodes
restart when they end. Without a display there is no viewer: :class:`NoDisplayError`.
"""
from __future__ import annotations

import os
import sys
import time

from skatesim.train.evaluation.evaluate import policy_controller
from skatesim.train.ppo.policy import load_policy
from skatesim.train.runs.checkpoints import checkpoint_path


class NoDisplayError(RuntimeError):
    """No screen to open the interactive viewer on."""


def has_display() -> bool:
    """A screen the viewer can open a window on (X11 or Wayland; macOS and Windows always)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(checkpoint, backend: str = "mujoco", seconds: float | None = None, stochastic: bool = False,
         seed: int = 0) -> None:
    """Show the checkpoint's policy skating until the window closes (or ``seconds`` pass)."""
    path = checkpoint_path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint '{path}' does not exist")
    if not has_display():
        raise NoDisplayError("no display (DISPLAY and WAYLAND_DISPLAY are unset), so no interactive viewer; "
                             "render a video instead: skatesim play --checkpoint RUN --video out.mp4")
    if "mujoco" not in sys.modules and os.environ.get("MUJOCO_GL") == "egl":
        os.environ["MUJOCO_GL"] = "glfw"  # skatesim defaults to EGL for offscreen; a window needs GLFW
    # mujoco and the modules that import it only now: MUJOCO_GL must be chosen before its first import
    import mujoco
    import mujoco.viewer

    from skatesim.backends.mujoco_compile import compile_scene, place_terrain
    from skatesim.backends.mujoco_render import pose_into

    policy, vec = load_policy(path, num_envs=1, backend=backend, seed=seed)
    env = vec.core
    compiled = compile_scene(env.scene)
    model, data = compiled.model, mujoco.MjData(compiled.model)
    control = policy_controller(policy, stochastic, seed=seed)
    obs = env.reset(seed=seed)
    t0, t = time.perf_counter(), 0
    with mujoco.viewer.launch_passive(model, data) as viewer:
        while viewer.is_running() and (seconds is None or t * env.control_dt < seconds):
            _, actions = control(env, obs, t)
            obs, *_ = env.step(actions)
            place_terrain(model, compiled, env.sim.shift[0], float(env.sim.amplitude_scale[0]))
            if compiled.hfield_id >= 0:
                viewer.update_hfield(compiled.hfield_id)
            pose_into(compiled, data, env.state)
            viewer.sync()
            t += 1
            time.sleep(max(0.0, t0 + t * env.control_dt - time.perf_counter()))  # real time
    env.close()

