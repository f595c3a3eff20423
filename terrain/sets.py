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

A set is verified when it is loaded, not trusted: the index records each file's
sha256 beside its metadata (shape, amplitude, friction, period, phase, seed,
ranges), and :func:`load_terrain_set` refuses, naming the file, the field, the
value the index records and the value found, a file that differs in any of them
(edited, truncated, swapped under another's name). An index with no terrains, or
one written before the hashes were recorded, is refused with the command that
regenerates it (the same arguments give the same terrains).
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import tempfile
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from skatesim import validation as v
from skatesim.description import DescriptionError, Terrain
from skatesim.terrain.heightfield import (DEFAULT_PERIOD, DEFAULT_X_RANGE, DEFAULT_Y_RANGE, grid_points,
                                          sinusoid_heightfield, terrain_mesh)

INDEX_NAME = "index.json"
FORMAT_VERSION = 2  # 2: each entry records its file's sha256
MESH_FORMATS = ("stl", "obj")
# The paper's evaluation family: A in [0, 0.2] m, mu in [0.5, 1].
DEFAULT_AMPLITUDE = (0.0, 0.2)
DEFAULT_FRICTION = (0.5, 1.0)
WHERE = "generate_terrain_set"
# A set larger than this needs force=True (the CLI's --force): a typo in --count
# or --spacing must not fill the disk.
MAX_SET_BYTES = 1 << 30
# Bytes per grid point on disk: 8 in the .npz, about 100 in a binary STL (two
# 50-byte triangles per cell), about 90 in an OBJ (a vertex line, two face lines).
BYTES_PER_POINT = {"npz": 8, "stl": 108, "obj": 98}


def _range(name: str, value, positive: bool) -> tuple[float, float]:
    """A (low, high) pair; a single number means (v, v)."""
    pair = (value, value) if np.ndim(value) == 0 else value
    return v.interval(WHERE, name, pair, minimum=0, open_min=positive, error=DescriptionError, kind="argument")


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


def terrain_bytes(terrain: Terrain) -> bytes:
    """One terrain as the bytes of its ``.npz`` (heights as float64, metadata as JSON text)."""
    arrays = {"metadata": np.array(json.dumps(terrain_metadata(terrain)))}
    if terrain.heights is not None:
        arrays["heights"] = np.asarray(terrain.heights, dtype=np.float64)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def save_terrain(terrain: Terrain, path: str | os.PathLike) -> Path:
    """Write one terrain as ``.npz`` (:func:`terrain_bytes`), atomically."""
    path = Path(path)
    data = terrain_bytes(terrain)
    with _atomic(path) as f:
        f.write(data)
    return path


def _terrain_from(source) -> Terrain:
    """The terrain in an open ``.npz`` source; a file whose heights disagree with its own
    metadata (none for a sinusoid, another shape) is refused."""
    with np.load(source, allow_pickle=False) as z:
        meta = json.loads(str(z["metadata"]))
        heights = np.array(z["heights"]) if "heights" in z.files else None
    if not isinstance(meta, dict):
        raise ValueError(f"its metadata is a {type(meta).__name__}, not an object")
    if heights is None and meta["kind"] != "flat":
        raise DescriptionError(f"it holds no 'heights' array, but its metadata says kind {meta['kind']!r}")
    if heights is not None and "shape" in meta and list(heights.shape) != list(meta["shape"]):
        raise DescriptionError(f"its 'heights' has shape {list(heights.shape)}, but its metadata says {meta['shape']}")
    return Terrain(heights=heights, x_range=tuple(meta["x_range"]), y_range=tuple(meta["y_range"]),
                   friction=meta["friction"], kind=meta["kind"], amplitude=meta["amplitude"],
                   period=meta["period"], phase=tuple(meta["phase"]), seed=meta["seed"])


def load_terrain(path: str | os.PathLike, data: bytes | None = None) -> Terrain:
    """Read a terrain written by :func:`save_terrain` (no pickles are loaded), from ``path``
    or from ``data``, that file's bytes already read. A file without ``heights`` (other than
    flat ground) or whose ``heights`` disagree with its metadata's shape is refused."""
    path = Path(path)
    try:
        return _terrain_from(path if data is None else io.BytesIO(data))
    except DescriptionError as e:
        raise DescriptionError(f"load_terrain: '{path}' holds an invalid terrain: {e}") from None
    except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as e:
        # a truncated, foreign or hand-edited file
        raise DescriptionError(f"load_terrain: '{path}' is not a readable skatesim terrain file "
                               f"({type(e).__name__}: {e})") from None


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
                         mesh_format: str | None = None, force: bool = False,
                         progress: Callable[[int, int], None] | None = None) -> Path:
    """Write ``count`` sinusoid terrains and their index into ``out_dir``.

    Terrain k draws, from :func:`terrain_rng` (seed, k): its amplitude
    uniformly in ``amplitude`` = (low, high), its friction uniformly in
    ``friction``, and the integer seed of its phase. ``mesh_format`` ("stl" or
    "obj") also writes each terrain's mesh (none by default); ``progress(done,
    count)`` is called after each terrain. Returns the index path.

    The index is rewritten after every terrain (``"complete": false`` until
    the last), so a killed generation leaves a readable record, and running
    the same arguments again finishes it. A folder holding another set is
    refused unless ``force``, which replaces that set whole; so is a set
    estimated past ``MAX_SET_BYTES`` on disk.
    """
    count = v.integer(WHERE, "count", count, minimum=1, error=DescriptionError, kind="argument")
    seed = v.integer(WHERE, "seed", seed, minimum=0, error=DescriptionError, kind="argument")
    amp = _range("amplitude", amplitude, positive=False)
    mu = _range("friction", friction, positive=True)
    p = v.number(WHERE, "period", period, minimum=0, open_min=True, error=DescriptionError, kind="argument")
    if mesh_format is not None:
        v.choice(WHERE, "mesh_format", mesh_format, MESH_FORMATS, error=DescriptionError, kind="argument")
    sp = v.number(WHERE, "spacing", spacing, minimum=0, open_min=True, error=DescriptionError, kind="argument")
    arguments = {"count": count, "seed": seed, "amplitude": list(amp), "period": p, "friction": list(mu),
                 "spacing": sp, "x_range": [float(c) for c in x_range], "y_range": [float(c) for c in y_range],
                 "mesh_format": mesh_format}
    # one grid at these settings, checked (and sized) before anything is written
    sinusoid_heightfield(0.0, p, x_range=x_range, y_range=y_range, spacing=sp)
    estimate = count * grid_points(x_range, y_range, sp) * BYTES_PER_POINT[mesh_format or "npz"]
    if estimate > MAX_SET_BYTES and not force:
        v.fail(WHERE, "count", count, f"makes a set of about {estimate / 2**20:,.0f} MiB at spacing {sp} "
               f"(more than {MAX_SET_BYTES / 2**20:,.0f} MiB); pass force=True (--force) to write it anyway",
               DescriptionError, "argument")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    free = shutil.disk_usage(out).free
    if estimate > free:
        raise DescriptionError(f"{WHERE}: the set needs about {estimate / 2**20:,.0f} MiB, but '{out}' has "
                               f"{free / 2**20:,.0f} MiB free")
    entries = _prepare_folder(out, arguments, force)
    index_path = out / INDEX_NAME
    for k in range(len(entries), count):
        rng = terrain_rng(seed, k)
        a_k = float(rng.uniform(*amp))
        mu_k = float(rng.uniform(*mu))
        seed_k = int(rng.integers(0, 2**32))
        terrain = sinusoid_heightfield(a_k, p, seed=seed_k, x_range=x_range, y_range=y_range,
                                       spacing=sp, friction=mu_k)
        stem = f"terrain_{k:03d}"
        data = terrain_bytes(terrain)
        with _atomic(out / f"{stem}.npz") as f:
            f.write(data)
        entry = {"index": k, "file": f"{stem}.npz", **terrain_metadata(terrain),
                 "sha256": hashlib.sha256(data).hexdigest()}
        if mesh_format is not None:
            entry["mesh"] = write_mesh(terrain, out / f"{stem}.{mesh_format}").name
        entries.append(entry)
        _write_index(index_path, arguments, entries, complete=len(entries) == count)
        if progress is not None:
            progress(k + 1, count)
    return index_path


def write_mesh(terrain: Terrain, path: Path) -> Path:
    """Write the terrain's triangulated grid as a mesh; the format is the suffix (.stl, .obj)."""
    fmt = path.suffix.lstrip(".")
    if fmt not in MESH_FORMATS:
        v.fail("write_mesh", "path", str(path), f"must end in one of {MESH_FORMATS}", DescriptionError, "argument")
    with _atomic(path) as f:
        terrain_mesh(terrain).export(file_obj=f, file_type=fmt)
    return path


def mesh_terrain_set(index_path: str | os.PathLike, mesh_format: str = "stl",
                     progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Write a mesh beside every terrain of an existing set and name it in the index (every
    terrain is verified against the index first: a tampered set gets no meshes)."""
    path = Path(index_path)
    index = read_index(path)
    entries = index["terrains"]
    arguments = dict(index.get("arguments", {}), mesh_format=mesh_format)
    terrains = [load_set_entry(path, index, k) for k in range(len(entries))]  # all verified before any write
    written = []
    for k, (e, terrain) in enumerate(zip(entries, terrains)):
        npz = path.parent / e["file"]
        written.append(write_mesh(terrain, npz.with_suffix(f".{mesh_format}")))
        e["mesh"] = written[-1].name
        if progress is not None:
            progress(k + 1, len(entries))
    _write_index(path, arguments, entries, complete=index.get("complete", True))
    return written


def _write_index(path: Path, arguments: dict, entries: list, complete: bool) -> None:
    index = {"format": "skatesim-terrain-set", "version": FORMAT_VERSION, "complete": complete,
             "arguments": arguments, "terrains": entries}
    with _atomic(path, "w") as f:
        json.dump(index, f, indent=2)
        f.write("\n")


def _prepare_folder(out: Path, arguments: dict, force: bool) -> list:
    """The entries already done (an unfinished set with the same arguments
    continues); another set in ``out`` is refused, or removed whole if ``force``."""
    index_path = out / INDEX_NAME
    old_files = sorted(out.glob("terrain_*.*"))
    if not index_path.is_file() and not old_files:
        return []
    if index_path.is_file() and not force:
        try:
            old = read_index(index_path)
        except DescriptionError:
            old = {}
        if (old.get("arguments") == arguments and not old.get("complete", True)
                and old.get("version") == FORMAT_VERSION):
            return list(old["terrains"])
    if not force:
        raise FileExistsError(f"{WHERE}: '{out}' already holds a terrain set ({len(old_files)} terrain files); "
                              "pass force=True (--force) to replace it, or choose another folder")
    index_path.unlink(missing_ok=True)  # first, so no reader pairs the old index with new files
    for f in old_files:
        f.unlink()
    return []


def read_index(index_path: str | os.PathLike) -> dict:
    """The parsed ``index.json`` of a terrain set, its structure checked (at least one terrain)."""
    path = Path(index_path)

    def bad(why: str):
        raise DescriptionError(f"read_index: '{path}' is not a skatesim terrain-set index: {why}")

    try:
        index = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        bad(f"{type(e).__name__}: {e}")
    if not isinstance(index, dict) or not isinstance(index.get("terrains"), list):
        bad("'terrains' must be a list of entries")
    if not index["terrains"]:
        bad("'terrains' is empty (a set holds at least one terrain)")
    for k, e in enumerate(index["terrains"]):
        if not isinstance(e, dict) or not isinstance(e.get("file"), str) or not e["file"]:
            bad(f"terrains[{k}] must be an object with a 'file' name")
        if Path(e["file"]).name != e["file"]:
            bad(f"terrains[{k}] file {e['file']!r} must be a file name in the set's folder")
    return index


def regenerate_command(index: dict, folder: Path) -> str:
    """The command that writes the set ``index`` describes again into ``folder``."""
    a = index.get("arguments") or {}
    if not {"count", "seed", "amplitude", "friction", "period", "spacing"} <= set(a):
        return f"skatesim terrain generate ... --force --out {folder} (with the arguments that made it)"
    mesh = f" --mesh {a['mesh_format']}" if a.get("mesh_format") else ""
    cmd = (f"skatesim terrain generate --count {a['count']} --seed {a['seed']} --amplitude {a['amplitude'][0]}:"
           f"{a['amplitude'][1]} --period {a['period']} --friction {a['friction'][0]}:{a['friction'][1]} "
           f"--spacing {a['spacing']}{mesh} --force --out {folder}")
    if [a.get("x_range"), a.get("y_range")] not in ([list(DEFAULT_X_RANGE), list(DEFAULT_Y_RANGE)], [None, None]):
        cmd = f"generate_terrain_set('{folder}', ..., x_range={a['x_range']}, y_range={a['y_range']}, force=True)"
    return cmd


def _field_mismatch(entry: dict, found: dict) -> tuple[str, object, object] | None:
    """The first field (shape, amplitude, friction, then the rest) whose index value differs."""
    order = ["shape", "amplitude", "friction"] + [k for k in found if k not in ("shape", "amplitude", "friction")]
    for k in order:
        if k in found and entry.get(k, "<absent>") != found[k]:
            return k, entry.get(k, "<absent>"), found[k]
    return None


def load_set_entry(index_path: Path, index: dict, k: int) -> Terrain:
    """Terrain k of a set, verified against its index entry: the file's metadata field by field
    (shape, amplitude, friction first), then its sha256. A mismatch is a DescriptionError naming
    the file, the field, what the index records and what the file holds."""
    entry = index["terrains"][k]
    path = index_path.parent / entry["file"]
    regen = regenerate_command(index, index_path.parent)
    if not isinstance(entry.get("sha256"), str):
        raise DescriptionError(f"load_terrain_set: '{index_path}' records no sha256 of '{entry['file']}' (a set "
                               f"written before skatesim verified its files); regenerate it: {regen}")
    try:
        data = path.read_bytes()
    except OSError as e:
        why = f"{type(e).__name__}: {e.strerror}"
        raise DescriptionError(f"load_terrain_set: '{path}' cannot be read ({why})") from None
    terrain = load_terrain(path, data)
    found = json.loads(json.dumps(terrain_metadata(terrain)))
    found["sha256"] = hashlib.sha256(data).hexdigest()
    bad = _field_mismatch(entry, found)
    if bad is not None:
        field, expected, got = bad
        raise DescriptionError(f"load_terrain_set: '{path}' field '{field}' = {got!r}, but {index_path.name} "
                               f"records {expected!r} (the file was changed, truncated or swapped; regenerate "
                               f"the set: {regen})")
    return terrain


def load_terrain_set(index_path: str | os.PathLike) -> list[Terrain]:
    """All terrains of a set, in index order (files resolved next to the index), each verified
    against its index entry (:func:`load_set_entry`); a set whose generation did not finish,
    with no terrains, or written without hashes is refused."""
    path = Path(index_path)
    index = read_index(path)
    if not index.get("complete", True):
        n = index.get("arguments", {}).get("count", "?")
        raise DescriptionError(f"load_terrain_set: '{path}' is an unfinished set ({len(index['terrains'])} of "
                               f"{n} terrains); run the same 'terrain generate' again to finish it")
    return [load_set_entry(path, index, k) for k in range(len(index["terrains"]))]
