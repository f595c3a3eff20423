"""Checkpoints of a run: loaded as plain data and checked, resolved from what a user
names (a file, a run directory, its checkpoints/ folder, ``pretrained:NAME``), the
newest readable one for a resume.

A checkpoint holds plain data only (tensors, numbers, strings, lists, dicts), so it
loads with ``torch.load(weights_only=True)``: a file from someone else cannot run code.
"""
from __future__ import annotations

import io
import json
import logging
import os
import sys
from pathlib import Path

import torch

from skatesim import pretrained
from skatesim.train.runs.meta import CheckpointMeta, MetaError
from skatesim.train.runs.rundir import atomic_write_bytes

log = logging.getLogger("skatesim.train")

AVERAGED_NAME = "averaged.pt"  # the final policy of a run with average_from (train/ppo/averaging.py)


class CheckpointError(ValueError):
    """A checkpoint that does not fit (another observation or action space) or is unreadable."""


def load_checkpoint(path) -> dict:
    """A skatesim checkpoint, loaded as plain data only (``weights_only=True``:
    a pickled object is refused, never run) and checked: its structure, and
    that every network tensor is finite. ``pretrained:NAME`` is a policy shipped
    in the package."""
    if pretrained.is_spec(path):
        ckpt = pretrained.checkpoint_dict(str(path))
        check_structure(Path(str(path)), ckpt)
        return ckpt
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint '{path}' does not exist")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise CheckpointError(f"checkpoint '{path}' cannot be read ({type(e).__name__}: {e.strerror})") from None
    ckpt = pretrained.load_plain(path, data, error=CheckpointError)
    check_structure(path, ckpt)
    return ckpt


def check_structure(path: Path, ckpt) -> None:
    def bad(why: str):
        raise CheckpointError(f"checkpoint '{path}' {why}")

    if not isinstance(ckpt, dict):
        bad(f"holds a {type(ckpt).__name__}, not a checkpoint dict")
    for key in ("actor_state_dict", "critic_state_dict"):
        sd = ckpt.get(key)
        if not isinstance(sd, dict) or not sd:
            bad(f"has no '{key}' (not an rsl_rl checkpoint)")
        for name, t in sd.items():
            if not isinstance(t, torch.Tensor):
                bad(f"'{key}' entry '{name}' is a {type(t).__name__}, not a tensor")
            if t.is_floating_point() and not torch.isfinite(t).all():
                bad(f"tensor '{key}.{name}' holds NaN or infinite values")
    if not isinstance(ckpt.get("iter"), int):
        beside = path.parent / pretrained.MANIFEST
        bad("has no integer 'iter'" + (f" (a shipped policy's weights, beside its {beside.name}: only the package's own "
                                       "are read whole, as pretrained:NAME; see skatesim pretrained list)"
                                       if beside.is_file() else ""))


def checkpoint_meta(ckpt: dict) -> CheckpointMeta:
    """The skatesim metadata a checkpoint carries (config, sizes, counters): the one reader of
    ``ckpt["infos"]["skatesim"]``."""
    infos = ckpt.get("infos") or {}
    try:
        return CheckpointMeta.from_dict(infos.get("skatesim") if isinstance(infos, dict) else None)
    except MetaError as e:
        raise CheckpointError(str(e)) from None


def check_compatible(meta: CheckpointMeta, num_obs: int, num_actions: int, what: str = "this environment") -> None:
    """Refuse a checkpoint made for other observation or action sizes."""
    if meta.num_obs != num_obs or meta.num_actions != num_actions:
        raise CheckpointError(
            f"checkpoint for {meta.system} {meta.task} has observation shape ({meta.num_obs},) and "
            f"action shape ({meta.num_actions},), but {what} has observation shape ({num_obs},) and "
            f"action shape ({num_actions},)")


def check_same_networks(meta: CheckpointMeta, hidden_dims) -> None:
    """Refuse to start a run from a checkpoint whose networks have other hidden layers (a
    ``wide`` run's 2 x 256 into a 2 x 64 run): said before anything is written, with the fix."""
    theirs = (meta.config.get("ppo") or {}).get("hidden_dims")
    if theirs is not None and tuple(theirs) != tuple(hidden_dims):
        raise CheckpointError(
            f"checkpoint's networks have hidden layers {list(theirs)}, but this run's have {list(hidden_dims)}: "
            f"pass --set ppo.hidden_dims={list(theirs)} (or a recipe with those networks) to continue it")


def checkpoint_path(path) -> Path:
    """A checkpoint file, a run directory or its ``checkpoints/`` folder (the latest
    checkpoint), or ``pretrained:NAME`` (a policy shipped in the package)."""
    if pretrained.is_spec(path):
        return Path(pretrained.PREFIX + pretrained.folder(str(path)).name)
    p = Path(path)
    shipped = p if p.is_dir() else p.parent
    if (shipped / pretrained.MANIFEST).is_file() and shipped.resolve().parent == pretrained.ROOT.resolve():
        # a shipped policy's folder or its weights file: its weights alone are no checkpoint
        return Path(pretrained.PREFIX + shipped.name)
    if p.is_dir():
        # RUN/checkpoints holds latest.json itself: its run is the parent
        latest = latest_checkpoint(p.parent if (p / "latest.json").is_file() else p)
        if latest is None:
            numbered = sorted(p.glob("model_*.pt"), key=lambda f: int(f.stem.split("_")[-1])
                              if f.stem.split("_")[-1].isdigit() else -1)
            if not numbered:
                raise FileNotFoundError(f"'{p}' is neither a run directory nor a checkpoints folder: "
                                        "no checkpoints/latest.json, latest.json or model_*.pt")
            latest = numbered[-1]
        return latest
    return p


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint ``checkpoints/latest.json`` names (None if there is none). It may name
    only a file of that folder: a pointer out of the run (``../../elsewhere.pt``) is refused."""
    pointer = Path(run_dir) / "checkpoints" / "latest.json"
    if not pointer.is_file():
        return None
    try:
        name = json.loads(pointer.read_text())["checkpoint"]
    except (ValueError, KeyError, TypeError) as e:
        raise CheckpointError(f"'{pointer}' is unreadable ({type(e).__name__}: {e})") from None
    if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
        raise CheckpointError(f"'{pointer}' names {name!r}, not a file of its own folder {pointer.parent}: "
                              "refused (latest.json may only name a checkpoint inside its run directory)")
    return pointer.parent / name


def checkpoint_bytes(spec) -> tuple[bytes, CheckpointMeta]:
    """The bytes of the checkpoint ``spec`` names (anything :func:`checkpoint_path` takes:
    a file, a run directory, a shipped folder, ``pretrained:NAME``) and its skatesim metadata,
    checked as :func:`load_checkpoint` checks; a shipped policy comes as the checkpoint dict
    a run writes. For drivers that send a checkpoint to workers as a value."""
    path = checkpoint_path(spec)
    ckpt = load_checkpoint(path)
    meta = checkpoint_meta(ckpt)
    if pretrained.is_spec(path):
        buf = io.BytesIO()
        torch.save(ckpt, buf)
        return buf.getvalue(), meta
    try:
        return Path(path).read_bytes(), meta
    except OSError as e:
        raise OSError(e.errno, e.strerror, str(path)) from None


def saved_iteration(p: Path) -> int:
    """The iteration of a ``model_<it>.pt`` file; -1 for any other name."""
    try:
        return int(p.stem.split("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def checkpoints_newest_first(run_dir: Path) -> list[Path]:
    return sorted((Path(run_dir) / "checkpoints").glob("model_*.pt"), key=saved_iteration, reverse=True)


def load_resume_checkpoint(run_dir: Path) -> tuple[Path, dict]:
    """The newest readable checkpoint of a run: the one latest.json names, or,
    if that one is truncated or unreadable, the newest intact one before it (with a warning)."""
    try:
        named = latest_checkpoint(run_dir)
    except CheckpointError as e:
        log.warning("%s", e)
        named = None
    candidates = checkpoints_newest_first(run_dir)
    if named is not None and named.name == AVERAGED_NAME:
        # the average is a policy, not a training state: a run extended past it continues
        # from its last trained weights (the newest model_<it>.pt), as it would have unaveraged
        named = None
    if named is not None:
        candidates = [named] + [p for p in candidates if p != named]
    if not candidates:
        raise FileNotFoundError(f"nothing to resume in '{run_dir}': no checkpoints")
    problems = []
    for p in candidates:
        try:
            ckpt = load_checkpoint(p)
            checkpoint_meta(ckpt)
        except FileNotFoundError as e:
            problems.append(str(e))
            continue
        except CheckpointError as e:
            problems.append(f"{e} (moved aside to '{move_aside(p)}')")
            continue
        if problems:
            msg = f"resuming from '{p}' instead: " + "; ".join(problems)
            if named is not None and not named.is_file():  # later readers of the run find the good one
                write_latest(Path(run_dir), p)
            log.warning("%s", msg)
            print(f"skatesim train: warning: {msg}", file=sys.stderr)
        return p, ckpt
    raise CheckpointError(f"no readable checkpoint in '{run_dir}': " + "; ".join(problems))


BAD_SUFFIX = ".bad"


def move_aside(path: Path) -> Path:
    """Rename an unreadable checkpoint to ``NAME.bad`` (numbered if taken), out of the names
    every reader globs (``model_*.pt``), so a later command does not trip on it; returns the new path."""
    path = Path(path)
    target, k = path.with_name(path.name + BAD_SUFFIX), 1
    while target.exists():
        target, k = path.with_name(f"{path.name}{BAD_SUFFIX}{k}"), k + 1
    try:
        os.replace(path, target)
    except OSError as e:
        raise OSError(e.errno, e.strerror, str(path)) from None
    return target


def write_latest(run_dir: Path, checkpoint: Path) -> None:
    """Point ``checkpoints/latest.json`` at ``checkpoint`` (a file of that folder), atomically."""
    atomic_write_bytes(Path(run_dir) / "checkpoints" / "latest.json",
                       json.dumps({"checkpoint": Path(checkpoint).name, "iteration": saved_iteration(checkpoint)}).encode())


def checkpoint_file(run_dir: Path, iteration: int) -> Path:
    return Path(run_dir) / "checkpoints" / f"model_{iteration}.pt"


def missing_checkpoints(run_dir: Path, iterations: list[int]) -> list[Path]:
    """The checkpoints of ``iterations`` that the run directory lacks."""
    return [p for p in (checkpoint_file(run_dir, i) for i in iterations) if not p.is_file()]
