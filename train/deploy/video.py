"""Play a policy (or the open-loop gait) and write an MP4 rendered by MuJoCo offscreen."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from skatesim.atomic import write_all
from skatesim.backends.mujoco_render import SceneRenderer
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.train.evaluation.evaluate import gait_controller, policy_controller
from skatesim.train.ppo.policy import load_policy
from skatesim.train.runs.checkpoints import checkpoint_path
from skatesim.validation import fail, number


def play(checkpoint=None, backend: str = "mujoco", video=None, seconds: float = 10.0, stochastic: bool = False,
         system: str = "ss", width: int = 640, height: int = 480, seed: int = 0, progress=None) -> dict:
    """Render ``seconds`` of one episode; without a checkpoint, the open-loop gait on ``system``
    (fs-js plays it as the joint targets IK gives). ``progress(done, total)`` after each frame."""
    import imageio.v2 as imageio  # optional heavy dependency: only writing a video needs it

    seconds = number("play", "seconds", seconds, minimum=0, open_min=True, kind="argument")
    if checkpoint is not None:
        policy, vec = load_policy(checkpoint_path(checkpoint), num_envs=1, backend=backend, seed=seed)
        env = vec.core
        control = policy_controller(policy, stochastic, seed=seed)
    else:
        env = SkateBatchEnv(EnvConfig(system=system, backend=backend, num_envs=1, seed=seed))
        control = gait_controller()
    fps = int(round(1.0 / env.control_dt))
    steps = int(round(seconds / env.control_dt))
    if steps < 1:
        env.close()
        fail("play", "seconds", seconds, f"must be at least one control step ({env.control_dt:g} s)", kind="argument")
    renderer = SceneRenderer(env.scene, width, height)
    obs = env.reset(seed=seed)
    frames = []
    x0 = float(env.state.base_pos[0, 0])
    for t in range(steps):
        kind, value = control(env, obs, t)
        obs, *_ = env.step(value) if kind == "actions" else env.step_targets(value)
        frames.append(renderer.render(env.state, env.sim.shift[0], env.sim.amplitude_scale[0]))
        if progress is not None:
            progress(t + 1, steps)
    x1 = float(env.state.base_pos[0, 0])
    renderer.close()
    env.close()
    out = {"frames": len(frames), "seconds": len(frames) / fps, "fps": fps, "distance_x_m": x1 - x0,
           "pixel_std": float(np.std(np.stack(frames[:: max(1, len(frames) // 20)])))}
    if video is not None:
        video = Path(video)
        # ffmpeg writes a file: encode in a scratch folder, then put the bytes in place whole
        # (a failed write, a full disk, leaves nothing beside the target and names it)
        with tempfile.TemporaryDirectory(prefix="skatesim-video-") as tmp:
            scratch = Path(tmp) / f"video{video.suffix or '.mp4'}"
            imageio.mimwrite(scratch, frames, fps=fps, codec="libx264", quality=7, macro_block_size=8)
            write_all({video: scratch.read_bytes()})
        out["video"] = str(video)
    return out
