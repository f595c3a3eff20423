"""Terrain sets: many seeded sinusoid terrains on disk, with an index.

A set is a folder holding, per terrain k, ``terrain_KKK.npz`` (the height grid
and its metadata, the file the backends load) and one ``index.json`` that lists
every terrain and the arguments that made the set. Meshes (``terrain_KKK.stl``
or ``.obj``: the same grid triangulated, for viewers and mesh-based engines)
are written only on request (``mesh_format``, or :func:`mesh_terrain_set` on an
existing set): nothing in training or evaluation reads them, and at 1.3 MB an
OBJ each they were 90 % of a 100-terrain set. Sets written with meshes (the
index names them under ``"mesh"``) load the same way.

Terrain k's randomness comes only from (seed, k), through
``numpy.random.SeedSequence(seed, spawn_key=(k,))`` (the k-th child that
``SeedSequence(seed).spawn`` would give), so terrain k is the same whatever
``count`` is, and one seed always gives the same set. Every file is written to
a temporary file in the folder and moved into place with ``os.replace``, so a
reader never sees a half-written file; the index is written last.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from skatesim.description import DescriptionError, Terrain
from skatesim.terrain.heightfield import (DEFAULT_PERIOD, DEFAULT_X_RANGE, DEFAULT_Y_RANGE,
                                          sinusoid_heightfield, terrain_mesh)

INDEX_NAME = "index.json"
FORMAT_VERSION = 1
MESH_FORMATS = ("stl", "obj")
# The paper's evaluation family: A in [0, 0.2] m, mu in [0.5, 1].
DEFAULT_AMPLITUDE = (0.0, 0.2)
DEFAULT_FRICTION = (0.5, 1.0)


def _err(name: str, value, why: str) -> DescriptionError:
    return DescriptionError(f"generate_terrain_set: argument '{name}' = {value!r} {why}")


def _range(name: str, value, positive: bool) -> tuple[float, float]:
    """A (low, high) pair; a single number means (v, v)."""
    try:
        lo, hi = (value, value) if np.ndim(value) == 0 else value
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise _err(name, value, "must be a number or a (low, high) pair") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise _err(name, value, "must be finite")
    if lo > hi:
        raise _err(name, value, "is inverted: low must be <= high")
    if positive and lo <= 0:
        raise _err(name, value, "must be > 0")
    if not positive and lo < 0:
        raise _err(name, value, "must be >= 0")
    return lo, hi


@contextmanager
def _atomic(path: Path, mode: str = "wb") -> Iterator:
    """Open a temporary file next to ``path``; on success move it onto ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a terrain set is meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def terrain_metadata(terrain: Terrain) -> dict:
    """The JSON-able description of a terrain (everything but the heights)."""
    meta = {
        "kind": terrain.kind, "amplitude": terrain.amplitude, "period": terrain.period,
        "phase": list(terrain.phase), "seed": terrain.seed, "friction": terrain.friction,
        "x_range": list(terrain.x_range), "y_range": list(terrain.y_range),
    }
    if terrain.heights is not None:
        dx, dy = terrain.spacing
        meta.update(spacing=[dx, dy], shape=list(terrain.heights.shape))
    return meta


def save_terrain(terrain: Terrain, path: str | os.PathLike) -> Path:
    """Write one terrain as ``.npz`` (heights as float64, metadata as JSON text)."""
    path = Path(path)
    arrays = {"metadata": np.array(json.dumps(terrain_metadata(terrain)))}
    if terrain.heights is not None:
        arrays["heights"] = np.asarray(terrain.heights, dtype=np.float64)
    with _atomic(path) as f:
        np.savez(f, **arrays)
    return path


def load_terrain(path: str | os.PathLike) -> Terrain:
    """Read a terrain written by :func:`save_terrain` (no pickles are loaded)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["metadata"]))
            heights = np.array(z["heights"]) if "heights" in z.files else None
    except (OSError, KeyError, ValueError) as e:
        raise DescriptionError(f"load_terrain: '{path}' is not a skatesim terrain file ({e})") from None
    return Terrain(heights=heights, x_range=tuple(meta["x_range"]), y_range=tuple(meta["y_range"]),
                   friction=meta["friction"], kind=meta["kind"], amplitude=meta["amplitude"],
                   period=meta["period"], phase=tuple(meta["phase"]), seed=meta["seed"])


def terrain_rng(seed: int, k: int) -> np.random.Generator:
    """The generator of terrain k of the set with ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))


def generate_terrain_set(out_dir: str | os.PathLike, count: int, seed: int,
                         amplitude: float | Sequence[float] = DEFAULT_AMPLITUDE,
                         period: float = DEFAULT_PERIOD,
                         friction: float | Sequence[float] = DEFAULT_FRICTION, *,
                         spacing: float = 0.1,
                         x_range: Sequence[float] = DEFAULT_X_RANGE,
                         y_range: Sequence[float] = DEFAULT_Y_RANGE,
                         mesh_format: str | None = None,
                         progress: Callable[[int, int], None] | None = None) -> Path:
    """Write ``count`` sinusoid terrains and their index into ``out_dir``.

    Terrain k draws, from :func:`terrain_rng` (seed, k): its amplitude
    uniformly in ``amplitude`` = (low, high), its friction uniformly in
    ``friction``, and the integer seed of its phase. ``mesh_format`` ("stl" or
    "obj") also writes each terrain's mesh; ``progress(done, count)`` is called
    after each terrain. Returns the index path.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise _err("count", count, "must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise _err("seed", seed, "must be a non-negative integer")
    amp = _range("amplitude", amplitude, positive=False)
    mu = _range("friction", friction, positive=True)
    try:
        p = float(period)
    except (TypeError, ValueError):
        raise _err("period", period, "must be a number") from None
    if not (math.isfinite(p) and p > 0):
        raise _err("period", period, "must be a finite number > 0")
    if mesh_format is not None and mesh_format not in MESH_FORMATS:
        raise _err("mesh_format", mesh_format, f"must be one of {MESH_FORMATS}")

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for k in range(int(count)):
        rng = terrain_rng(int(seed), k)
        a_k = float(rng.uniform(*amp))
        mu_k = float(rng.uniform(*mu))
        seed_k = int(rng.integers(0, 2**32))
        terrain = sinusoid_heightfield(a_k, p, seed=seed_k, x_range=x_range, y_range=y_range,
                                       spacing=spacing, friction=mu_k)
        stem = f"terrain_{k:03d}"
        save_terrain(terrain, out / f"{stem}.npz")
        entry = {"index": k, "file": f"{stem}.npz", **terrain_metadata(terrain)}
        if mesh_format is not None:
            entry["mesh"] = write_mesh(terrain, out / f"{stem}.{mesh_format}").name
        entries.append(entry)
        if progress is not None:
            progress(k + 1, int(count))
    index = {
        "format": "skatesim-terrain-set", "version": FORMAT_VERSION,
        "arguments": {"count": int(count), "seed": int(seed), "amplitude": list(amp), "period": p,
                      "friction": list(mu), "spacing": float(spacing), "x_range": list(x_range),
                      "y_range": list(y_range), "mesh_format": mesh_format},
        "terrains": entries,
    }
    index_path = out / INDEX_NAME
    _write_index(index, index_path)
    return index_path


def _write_index(index: dict, index_path: Path) -> None:
    with _atomic(index_path, "w") as f:
        json.dump(index, f, indent=2)
        f.write("\n")


def write_mesh(terrain: Terrain, path: Path) -> Path:
    """Write the terrain's triangulated grid as a mesh; the format is the suffix (.stl, .obj)."""
    fmt = path.suffix.lstrip(".")
    if fmt not in MESH_FORMATS:
        raise _err("mesh_format", fmt, f"must be one of {MESH_FORMATS}")
    with _atomic(path) as f:
        terrain_mesh(terrain).export(file_obj=f, file_type=fmt)
    return path


def mesh_terrain_set(index_path: str | os.PathLike, mesh_format: str = "stl",
                     progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Write a mesh beside every terrain of an existing set and name it in the index."""
    path = Path(index_path)
    index = read_index(path)
    entries = index["terrains"]
    written = []
    for k, e in enumerate(entries):
        npz = path.parent / e["file"]
        written.append(write_mesh(load_terrain(npz), npz.with_suffix(f".{mesh_format}")))
        e["mesh"] = written[-1].name
        if progress is not None:
            progress(k + 1, len(entries))
    index.setdefault("arguments", {})["mesh_format"] = mesh_format
    _write_index(index, path)
    return written


def read_index(index_path: str | os.PathLike) -> dict:
    """The parsed ``index.json`` of a terrain set."""
    path = Path(index_path)
    try:
        index = json.loads(path.read_text())
        index["terrains"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DescriptionError(f"read_index: '{path}' is not a skatesim terrain-set index ({e})") from None
    return index


def load_terrain_set(index_path: str | os.PathLike) -> list[Terrain]:
    """All terrains of a set, in index order (files resolved next to the index)."""
    path = Path(index_path)
    return [load_terrain(path.parent / e["file"]) for e in read_index(path)["terrains"]]
