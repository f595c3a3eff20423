"""Export a trained policy to one self-contained ONNX file (observation normaliser included).

The graph maps ``obs`` (float32, [batch, num_obs]) to ``actions`` ([batch,
num_actions]); the batch axis is dynamic. Two action conventions:

- ``rsl_rl`` (default): float32 in {-1, 0, +1}, as the policy acts on
  :class:`~skatesim.envs.vec_env.SkateVecEnv` (-eps, 0, +eps per reference);
- ``gymnasium``: int64 in {0, 1, 2}, the ``MultiDiscrete([3] * A)`` indices the
  Gymnasium ids take.

The weights live inside the ``.onnx`` file (no ``.onnx.data`` beside it), and
the model's metadata records the system, task, convention and observation names.
"""
from __future__ import annotations

import contextlib
import io
import logging
import tempfile
import warnings
from pathlib import Path

import torch

from skatesim.atomic import write_all
from skatesim.train.ppo.policy import load_policy
from skatesim.train.runs.checkpoints import checkpoint_path

CONVENTIONS = ("rsl_rl", "gymnasium")
INPUT_NAME, OUTPUT_NAME = "obs", "actions"


class _GymnasiumIndices(torch.nn.Module):
    """The policy's {-1, 0, +1} actions as MultiDiscrete indices {0, 1, 2} (int64)."""

    def __init__(self, policy: torch.nn.Module):
        super().__init__()
        self.policy = policy

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (self.policy(obs) + 1.0).to(torch.int64)


@contextlib.contextmanager
def _quiet_exporter():
    """Keep torch.onnx's and onnxscript's log lines and warnings off the user's terminal."""
    loggers = [logging.getLogger(n) for n in ("torch.onnx", "torch._dynamo", "torch.export", "onnxscript")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def export_onnx(checkpoint, out, action_convention: str = "rsl_rl") -> Path:
    """Write the checkpoint's deterministic policy to ``out`` as one ONNX file."""
    import onnx

    if action_convention not in CONVENTIONS:
        raise ValueError(f"action convention must be one of {CONVENTIONS}, got {action_convention!r}")
    out = Path(out)
    policy, env = load_policy(checkpoint_path(checkpoint), num_envs=1)
    names = env.core.layout.names
    env.close()
    module = policy.runner.alg.get_policy().as_onnx(verbose=False).to("cpu").eval()
    if action_convention == "gymnasium":
        module = _GymnasiumIndices(module).eval()
    dummy = torch.zeros(2, policy.meta.num_obs)
    with tempfile.TemporaryDirectory() as tmp, _quiet_exporter():
        raw = Path(tmp) / "policy.onnx"
        torch.onnx.export(module, (dummy,), str(raw), input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                          dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}},
                          opset_version=18, dynamo=True, external_data=False)
        model = onnx.load(str(raw))  # pulls in any external data the exporter wrote anyway
    meta = {"skatesim.system": policy.meta.system, "skatesim.task": policy.meta.task,
            "skatesim.action_convention": action_convention,
            "skatesim.observation_names": ",".join(names)}
    for k, v in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    write_all({out: model.SerializeToString()})  # whole or nothing; a failure names the path
    return out


def describe_onnx(path) -> list[str]:
    """One line per graph input and output: name, element type, shape (symbolic batch)."""
    import onnx

    model = onnx.load(str(path), load_external_data=False)
    lines = []
    for kind, values in (("input", model.graph.input), ("output", model.graph.output)):
        for v in values:
            t = v.type.tensor_type
            dims = [d.dim_param or str(d.dim_value) for d in t.shape.dim]
            lines.append(f"{kind} {v.name}: {onnx.helper.tensor_dtype_to_np_dtype(t.elem_type)} [{', '.join(dims)}]")
    conv = {p.key: p.value for p in model.metadata_props}.get("skatesim.action_convention", "rsl_rl")
    lines.append("actions: " + ("int64 indices {0, 1, 2} (Gymnasium MultiDiscrete)" if conv == "gymnasium"
                                else "float32 {-1, 0, +1} (rsl_rl; -eps, 0, +eps per reference)"))
    return lines
