"""Policies shipped inside the package: the full reproduction's final networks.

Each shipped policy is a folder ``skatesim/pretrained/<NAME>/`` holding

    policy.pt       the actor and critic state dicts (plain tensors, nothing else:
                    ``torch.load(..., weights_only=True)`` reads it)
    manifest.json   the exact training config, env steps, seed, wall-clock, the
                    commit that trained it, hashes of the robot description and of
                    the env config it expects, and the metrics measured at export,
                    each with the command that measured it
    progress.csv    the training run's per-iteration curve

Names read ``<task>_<system>_<engine it was trained in>_<recipe>``. Anywhere a
checkpoint is accepted, ``pretrained:NAME`` names one of them (``skatesim eval
--checkpoint pretrained:goal_fs-cs_mujoco_paper``), and ``load(NAME)`` gives the
policy in Python. A policy whose robot description or env config no longer
matches the current code still loads, with a warning naming what differs;
``tests/test_pretrained.py`` checks that each still reaches its manifest's figures.
"""
from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

PREFIX = "pretrained:"
# SKATESIM_PRETRAINED_DIR points at another folder of the same layout (tests, own policies)
ROOT = Path(os.environ.get("SKATESIM_PRETRAINED_DIR") or Path(__file__).resolve().parent)
WEIGHTS, MANIFEST, CURVE = "policy.pt", "manifest.json", "progress.csv"


class PretrainedMismatchWarning(UserWarning):
    """A shipped policy expects a robot description or env config the current code does not give."""


def names() -> list[str]:
    """The shipped policies, sorted."""
    return sorted(p.name for p in ROOT.iterdir() if (p / MANIFEST).is_file())


def is_spec(checkpoint) -> bool:
    """True for a ``pretrained:NAME`` checkpoint argument."""
    return isinstance(checkpoint, (str, Path)) and str(checkpoint).startswith(PREFIX)


def folder(name: str) -> Path:
    """The folder of shipped policy ``name`` (``pretrained:`` prefix allowed)."""
    name = str(name)[len(PREFIX):] if is_spec(name) else str(name)
    d = ROOT / name
    if not (d / MANIFEST).is_file():
        raise FileNotFoundError(f"no shipped policy '{name}'; shipped: {', '.join(names()) or 'none'} "
                                f"(skatesim pretrained list)")
    return d


def manifest(name: str) -> dict:
    """The manifest of shipped policy ``name``."""
    return json.loads((folder(name) / MANIFEST).read_text())


def curve_path(name: str) -> Path:
    """The training run's progress.csv for shipped policy ``name``."""
    return folder(name) / CURVE


def sha256_text(text: str) -> str:
    """Hex sha256 of ``text`` (UTF-8)."""
    return hashlib.sha256(text.encode()).hexdigest()


def robot_description_hash(system: str) -> str:
    """sha256 of the robot description ``system`` compiles from (every physical parameter)."""
    from skatesim.robots import load_robot
    from skatesim.systems import ROBOT_OF_SYSTEM

    return sha256_text(repr(load_robot(ROBOT_OF_SYSTEM[system])))


def canonical_env_config(env_dict: dict) -> dict:
    """An env config dict as the current EnvConfig reads and writes it back (fields the
    code no longer has are dropped, new ones take their defaults)."""
    import dataclasses

    from skatesim.envs.config import EnvConfig

    known = {f.name for f in dataclasses.fields(EnvConfig)}
    kept = {k: v for k, v in env_dict.items() if k in known}
    return json.loads(json.dumps(EnvConfig.from_dict(kept).to_dict()))


def env_config_hash(env_dict: dict) -> str:
    """sha256 of an env config, canonical JSON (sorted keys)."""
    return sha256_text(json.dumps(env_dict, sort_keys=True))


def differences(m: dict) -> list[str]:
    """What the current code gives differently from what shipped policy ``m`` expects."""
    exp = m["expects"]
    out = []
    now = robot_description_hash(m["system"])
    if now != exp["robot_description_sha256"]:
        out.append(f"robot description '{exp['robot']}' (sha256 {exp['robot_description_sha256'][:12]} at export, "
                   f"{now[:12]} now)")
    shipped = exp["env_config"]
    current = canonical_env_config(shipped)
    changed = sorted(k for k in set(shipped) | set(current) if shipped.get(k, "<absent>") != current.get(k, "<absent>"))
    if changed or env_config_hash(current) != exp["env_config_sha256"]:
        detail = ", ".join(f"{k}: {shipped.get(k, '<absent>')!r} -> {current.get(k, '<absent>')!r}" for k in changed)
        out.append(f"env config (sha256 {exp['env_config_sha256'][:12]} at export, {env_config_hash(current)[:12]} "
                   f"now{': ' + detail if detail else ''})")
    return out


def checkpoint_dict(name: str, warn: bool = True) -> dict:
    """The shipped policy as the checkpoint dict a training run writes (networks and
    skatesim metadata, no optimiser state); warns if it no longer matches the code."""
    import torch

    d = folder(name)
    m = manifest(d.name)
    if warn:
        diff = differences(m)
        if diff:
            warnings.warn(f"shipped policy '{d.name}' was exported for another "
                          f"{' and '.join(diff)}; its figures may no longer hold (regenerate: {m['regenerate']})",
                          PretrainedMismatchWarning, stacklevel=3)
    nets = torch.load(d / WEIGHTS, weights_only=True, map_location="cpu")
    return {**nets, "iter": m["checkpoint_meta"]["iteration"], "infos": {"skatesim": m["checkpoint_meta"]}}


def total_size_bytes() -> int:
    """Bytes of every shipped file (weights, manifests, curves)."""
    return sum(f.stat().st_size for n in names() for f in (ROOT / n).iterdir() if f.is_file())
