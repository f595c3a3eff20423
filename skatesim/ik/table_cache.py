"""The IK table's disk cache: one ``.npz`` per table, verified at load, never trusted.

A cache file holds the table's values ``q`` and three records of what they are:

    key             what the table depends on (:func:`describe_key`: the robot
                    description, the box and its eps, every solver setting); the
                    file is named by it
    builder         sha256 of that description and of the source of the IK code the
                    values come from (:func:`builder_code_sha256`)
    content_sha256  sha256 of the values themselves (:func:`table_sha256`)

:func:`read_table` returns the values only if all three match what this process
would build and every value is finite; otherwise it logs a warning naming the file
and why, and returns None, so the caller rebuilds and rewrites it. The check runs
once per load (hashing a 127 MB wide-box table takes about 0.1 s); lookups per step
never see it.
"""
from __future__ import annotations

import functools
import hashlib
import importlib
import json
import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from skatesim.description import Robot
from skatesim.ik.lattice import SkateBox
from skatesim.ik.solver import SkateIK

TABLE_FORMAT = 2  # bump when the solution definition changes (invalidates disk tables)
# the code a table's values come from: an edit to any of these rebuilds cached tables
BUILDER_MODULES = ("skatesim.ik.chain", "skatesim.ik.solver", "skatesim.ik.lattice", "skatesim.arrays")

log = logging.getLogger("skatesim.ik")


def describe_key(robot: Robot, box: SkateBox, solver: SkateIK) -> str:
    """What a table depends on: the whole description, the lattice, every solver setting."""
    return "\n".join([f"format={TABLE_FORMAT}", repr(robot), repr(box),
                      f"posture={solver.posture.tolist()!r}", f"tol={solver.tol!r}",
                      f"max_iters={solver.max_iters!r}", f"max_step={solver.max_step!r}",
                      f"damping={solver.damping!r}"])


@functools.lru_cache(maxsize=1)
def builder_code_sha256() -> str:
    """sha256 of the source of :data:`BUILDER_MODULES` (read once per process)."""
    h = hashlib.sha256()
    for name in BUILDER_MODULES:
        h.update(name.encode() + b"\0")
        try:
            h.update(Path(importlib.import_module(name).__file__).read_bytes())
        except (OSError, TypeError):  # no source on disk (a frozen build): the name stands in
            h.update(b"<no source>")
    return h.hexdigest()


def builder_sha256(description: str) -> str:
    """sha256 of a table's builder: its :func:`describe_key` text and the IK code."""
    return hashlib.sha256(f"{description}\ncode={builder_code_sha256()}".encode()).hexdigest()


def table_sha256(q: np.ndarray) -> str:
    """sha256 of a table's values (dtype, shape and bytes): any changed entry changes it."""
    a = np.ascontiguousarray(q)
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def default_cache_dir() -> Path:
    """``$SKATESIM_CACHE/ik`` if set, else ``~/.cache/skatesim/ik``."""
    root = os.environ.get("SKATESIM_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "skatesim") / "ik"


def _box_text(box: SkateBox) -> str:
    return json.dumps(box.__dict__)


def _why_not(q: np.ndarray, found: dict, want: dict, shape: tuple) -> str | None:
    """Why a read table (its records ``found``) is not the one wanted, or None if it is."""
    if (found["key"] != want["key"] or found["box"] != want["box"] or q.shape != shape
            or q.dtype != np.float64 or not np.all(np.isfinite(q))):
        return "holds another table (key, box, shape, dtype or non-finite values)"
    builder, content, want_builder = found["builder"], found["content_sha256"], want["builder"]
    if builder is None or content is None:
        return "records no hash of its values and builder (written by an older skatesim)"
    if builder != want_builder:
        return (f"was built by other IK code or settings (builder sha256 {builder[:12]} recorded, "
                f"{want_builder[:12]} now)")
    if table_sha256(q) != content:
        return "holds values that differ from the sha256 recorded with them (changed after it was written)"
    return None


def read_table(path: Path, key: str, builder: str, box: SkateBox, shape: tuple) -> np.ndarray | None:
    """The verified table in ``path``, or None if there is none; a file that cannot be
    read, holds another table, another builder's, or values that are not the ones its
    sha256 records is None too, with a warning naming it ("... rebuilding it"). Every
    member is read, so the zip's CRC covers each byte of them."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            q = f["q"]
            found = {k: (str(f[k]) if k in f.files else None) for k in ("key", "box", "builder", "content_sha256")}
    except Exception as e:  # noqa: BLE001 - any unreadable file (truncated, flipped bytes) is rebuilt
        log.warning("IK table %s cannot be read (%s: %s); rebuilding it", path, type(e).__name__, e)
        return None
    why = _why_not(q, found, {"key": key, "builder": builder, "box": _box_text(box)}, shape)
    if why is not None:
        log.warning("IK table %s %s; rebuilding it", path, why)
        return None
    return q


def write_table(path: Path, q: np.ndarray, key: str, builder: str, box: SkateBox) -> None:
    """Atomic write (temp file, fsync, rename), so concurrent builders never see half a
    table; a read-only or full cache only costs a rebuild next time (nothing is left)."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, q=q, key=np.array(key), builder=np.array(builder),
                     content_sha256=np.array(table_sha256(q)), box=np.array(_box_text(box)))
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as e:
        log.warning("IK table %s could not be written (%s); it is rebuilt next time", path, e)
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
