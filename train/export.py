"""Export a trained policy to ONNX (observation normaliser included)."""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

from skatesim.train.policy import checkpoint_path, load_policy


def export_onnx(checkpoint, out) -> Path:
    """Write ``out`` (and, if torch splits the weights out, ``out``.data beside it)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    policy, env = load_policy(checkpoint_path(checkpoint), num_envs=1)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        policy.runner.export_policy_to_onnx(str(out.parent), out.name)
    env.close()
    return out
