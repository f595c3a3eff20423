"""Policies shipped inside the package: the full reproduction's final networks.

Each shipped policy is a folder ``skatesim/pretrained/<NAME>/`` holding

    policy.pt       the actor and critic state dicts (plain tensors, nothing else:
                    ``torch.load(..., weights_only=True)`` reads it)
    manifest.json   the exact training config, env steps, seed, wall-clock, the
                    commit that trained it, hashes of the robot description and of
                    the env config it expects, and the metrics measured at export,
                    each with the command that measured it
    progress.csv    the training run's per-iteration curve

A shipped file is verified when it is read, never trusted: the manifest must be a
JSON object with the fields loading needs, and it records the sha256 of ``policy.pt``
(``weights_sha256``), which every load (:func:`checkpoint_dict`, hence
``pretrained:NAME`` in eval, ``--init-from``, ``load_pretrained``) checks before the
weights are unpickled (plain data only). An unreadable, malformed, changed or replaced
file is a :class:`PretrainedError` (a ValueError: the CLI prints it as one line, exit 2)
naming the file. :func:`record_weights_hash` writes the hash into a manifest
(``skatesim pretrained hash --write``), for weights known to be the right ones.

Names read ``<task>_<system>_<engine it was trained in>_<recipe>``. Anywhere a
checkpoint is accepted, ``pretrained:NAME`` names one of them (``skatesim eval
--checkpoint pretrained:goal_fs-cs_mujoco_paper``), and
``skatesim.train.ppo.policy.load_pretrained(NAME)`` gives the policy in Python. A policy whose robot description or env config no longer
matches the current code still loads, with a warning naming what differs;
``tests/pretrained/test_pretrained.py`` checks that each still reaches its manifest's figures.
"""
from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import pickle
import tempfile
import warnings
from pathlib import Path

from skatesim.envs.config import ADDED_LATER, RENAMED, EnvConfig, old_layout
from skatesim.robots import load_robot
from skatesim.systems import ROBOT_OF_SYSTEM

PREFIX = "pretrained:"
# SKATESIM_PRETRAINED_DIR points at another folder of the same layout (tests, own policies)
ROOT = Path(os.environ.get("SKATESIM_PRETRAINED_DIR") or Path(__file__).resolve().parent)
WEIGHTS, MANIFEST, CURVE = "policy.pt", "manifest.json", "progress.csv"
WEIGHTS_HASH = "weights_sha256"  # the manifest field holding policy.pt's sha256
# what loading and listing read from a manifest, and the JSON type each must have
MANIFEST_FIELDS = {"name": str, "task": str, "system": str, "trained_in": str, "env_steps": int, "seed": int,
                   "metrics": list, "expects": dict, "checkpoint_meta": dict, "regenerate": str}
EXPECTS_FIELDS = {"robot": str, "robot_description_sha256": str, "env_config_sha256": str, "env_config": dict}


class PretrainedMismatchWarning(UserWarning):
    """A shipped policy expects a robot description or env config the current code does not give."""


class PretrainedError(ValueError):
    """A shipped policy's manifest or weights that cannot be read, are malformed, or are not the
    bytes its manifest records; the message is one line naming the file."""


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
    """The manifest of shipped policy ``name`` (see :func:`read_manifest`)."""
    return read_manifest(folder(name) / MANIFEST)


def read_manifest(path: Path) -> dict:
    """A manifest file, checked: UTF-8 JSON, an object, holding :data:`MANIFEST_FIELDS` with
    their types (and an integer ``checkpoint_meta.iteration``); else :class:`PretrainedError`."""
    def bad(why: str):
        raise PretrainedError(f"shipped policy manifest '{path}' {why}")

    try:
        m = json.loads(Path(path).read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        bad(f"cannot be read ({type(e).__name__}: {getattr(e, 'strerror', None) or e})")
    if not isinstance(m, dict):
        bad(f"holds a JSON {type(m).__name__}, not an object")
    for key, kind in MANIFEST_FIELDS.items():
        if not isinstance(m.get(key), kind) or isinstance(m.get(key), bool):
            bad(f"has no {kind.__name__} field '{key}'")
    if not isinstance(m["checkpoint_meta"].get("iteration"), int):
        bad("has no integer 'checkpoint_meta.iteration'")
    for key, kind in EXPECTS_FIELDS.items():
        if not isinstance(m["expects"].get(key), kind):
            bad(f"has no {kind.__name__} field 'expects.{key}'")
    return m


def file_sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def verified_weights(name: str) -> bytes:
    """The bytes of shipped policy ``name``'s ``policy.pt``, read once and checked against
    the sha256 its manifest records (:class:`PretrainedError` naming the file if they differ,
    if it cannot be read, or if the manifest records none)."""
    d = folder(name)
    return _verified_weights(d, manifest(d.name))


def _verified_weights(d: Path, m: dict) -> bytes:
    path = d / WEIGHTS
    recorded = m.get(WEIGHTS_HASH)
    if not isinstance(recorded, str):
        raise PretrainedError(f"shipped policy manifest '{d / MANIFEST}' records no {WEIGHTS_HASH} of {WEIGHTS}; "
                              f"once the weights are known good: skatesim pretrained hash {d.name} --write")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise PretrainedError(f"checkpoint '{path}' cannot be read ({type(e).__name__}: {e.strerror})") from None
    found = hashlib.sha256(data).hexdigest()
    if found != recorded:
        raise PretrainedError(f"checkpoint '{path}' is not shipped policy '{d.name}': its sha256 {found[:16]} "
                              f"differs from the {recorded[:16]} its manifest records (changed, truncated or "
                              f"replaced; reinstall skatesim, or re-export it: {m['regenerate']})")
    return data


def load_plain(path: Path, data: bytes, error: type[Exception] = PretrainedError):
    """``torch.load(weights_only=True)`` of a checkpoint's bytes, every failure one ``error``
    line naming ``path``: a pickled object (a GLOBAL) is refused unloaded, never run."""
    import torch

    try:
        return torch.load(io.BytesIO(data), weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as e:
        # torch words every failure "Weights only load failed"; its detail line says which
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        detail = next((ln for ln in lines if "GLOBAL" in ln), None)
        if detail is None:
            why = next((ln for ln in lines if "operand" in ln.lower()), lines[0] if lines else type(e).__name__)
            raise error(f"checkpoint '{path}' cannot be read (not a checkpoint: {why})") from None
        raise error(f"checkpoint '{path}' holds more than plain data (tensors, numbers, strings) "
                    f"and is refused unloaded: {detail}") from None
    except Exception as e:  # noqa: BLE001 - a truncated or foreign file, whatever torch raises
        why = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise error(f"checkpoint '{path}' cannot be read ({type(e).__name__}: {why})") from None


def record_weights_hash(name: str) -> str:
    """Write the sha256 of shipped policy ``name``'s ``policy.pt`` into its manifest (atomically,
    its layout kept) and return it: for weights known to be the right ones (just exported, or
    checked with ``skatesim pretrained check``)."""
    d = folder(name)
    m = manifest(d.name)
    digest = file_sha256(d / WEIGHTS)
    out = {}
    for k, value in m.items():
        if k == WEIGHTS_HASH:
            continue
        if k == "expects":
            out[WEIGHTS_HASH] = digest
        out[k] = value
    out.setdefault(WEIGHTS_HASH, digest)
    text = (d / MANIFEST).read_text(encoding="utf-8")
    new = json.dumps(out, indent=1) + ("\n" if text.endswith("\n") else "")
    fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{MANIFEST}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(new)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, d / MANIFEST)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return digest


def curve_path(name: str) -> Path:
    """The training run's progress.csv for shipped policy ``name``."""
    return folder(name) / CURVE


def sha256_text(text: str) -> str:
    """Hex sha256 of ``text`` (UTF-8)."""
    return hashlib.sha256(text.encode()).hexdigest()


def robot_description_hash(system: str) -> str:
    """sha256 of the robot description ``system`` compiles from (every physical parameter)."""
    return sha256_text(repr(load_robot(ROBOT_OF_SYSTEM[system])))


def canonical_env_config(env_dict: dict) -> dict:
    """An env config dict (either layout) as the current EnvConfig reads it back, in the layout
    shipped manifests hash: fields the code no longer has are dropped, new ones take their
    defaults, fields added later are left out at the value they had before
    (:data:`skatesim.envs.config.ADDED_LATER`), and sections are spread back into the keys they
    had before (:func:`skatesim.envs.config.old_layout`), so a shipped policy keeps its hash."""
    known = {f.name for f in dataclasses.fields(EnvConfig)} | set(RENAMED)
    kept = {k: v for k, v in env_dict.items() if k in known}
    out = json.loads(json.dumps(old_layout(EnvConfig.from_dict(kept).to_dict())))
    # a field added later, at the value that reproduces the policies shipped before it, is left
    # out: their manifests lack it and mean that value, so it is no difference and no new hash
    return {k: v for k, v in out.items() if not (k in ADDED_LATER and v == ADDED_LATER[k])}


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
    shipped = old_layout(exp["env_config"])  # a manifest written in either layout reads the same
    current = canonical_env_config(shipped)
    changed = sorted(k for k in set(shipped) | set(current) if shipped.get(k, "<absent>") != current.get(k, "<absent>"))
    if changed or env_config_hash(current) != exp["env_config_sha256"]:
        detail = ", ".join(f"{k}: {shipped.get(k, '<absent>')!r} -> {current.get(k, '<absent>')!r}" for k in changed)
        out.append(f"env config (sha256 {exp['env_config_sha256'][:12]} at export, {env_config_hash(current)[:12]} "
                   f"now{': ' + detail if detail else ''})")
    return out


def checkpoint_dict(name: str, warn: bool = True) -> dict:
    """The shipped policy as the checkpoint dict a training run writes (networks and
    skatesim metadata, no optimiser state); warns if it no longer matches the code.
    The manifest and the weights are verified first (:func:`verified_weights`,
    :func:`load_plain`): any fault is a one-line :class:`PretrainedError` naming the file."""
    d = folder(name)
    m = manifest(d.name)
    data = _verified_weights(d, m)
    if warn:
        diff = differences(m)
        if diff:
            warnings.warn(f"shipped policy '{d.name}' was exported for another "
                          f"{' and '.join(diff)}; its figures may no longer hold (regenerate: {m['regenerate']})",
                          PretrainedMismatchWarning, stacklevel=3)
    nets = load_plain(d / WEIGHTS, data)
    if not isinstance(nets, dict):
        raise PretrainedError(f"checkpoint '{d / WEIGHTS}' holds a {type(nets).__name__}, not the networks' dict")
    return {**nets, "iter": m["checkpoint_meta"]["iteration"], "infos": {"skatesim": m["checkpoint_meta"]}}


def total_size_bytes() -> int:
    """Bytes of every shipped file (weights, manifests, curves)."""
    return sum(f.stat().st_size for n in names() for f in (ROOT / n).iterdir() if f.is_file())
