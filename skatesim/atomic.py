"""Exports written whole or not at all, for the core (``train`` has its own ``atomic_write_bytes``
for run directories; the core never imports it).

:func:`write_all` writes every file of an export (an MJCF scene and its height fields, say) to a
temporary beside its target, fsyncs them all, and only then renames them onto their targets: a
failure on any one (a full disk) removes every temporary and every folder it made, so the output
folder is as it was, and raises an OSError naming the path that failed.
"""
from __future__ import annotations

import os
import threading
from pathlib import Path

TMP_SUFFIX = ".tmp"  # the suffix train's run directories clean up after a killed writer


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}-{threading.get_native_id()}{TMP_SUFFIX}")


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; returns those made, deepest first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for d in reversed(missing):
        d.mkdir(exist_ok=True)
    return missing


def write_all(files: dict) -> list[Path]:
    """Write ``{path: bytes}`` so that either every file is in place or none changed; returns the paths."""
    targets = [(Path(p), data) for p, data in files.items()]
    made: list[Path] = []
    temps: list[Path] = []
    current = None
    try:
        for path, data in targets:
            current = path
            made += _make_parents(path.parent)
            tmp = _tmp_name(path)
            temps.append(tmp)
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
        for (path, _), tmp in zip(targets, temps):
            current = path
            os.replace(tmp, path)
    except BaseException as e:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
        for d in sorted(made, key=lambda d: len(d.parts), reverse=True):  # only the folders made here, if empty
            try:
                d.rmdir()
            except OSError:
                pass
        if isinstance(e, OSError):
            raise OSError(e.errno, e.strerror or os.strerror(e.errno or 0), str(current)) from None
        raise
    return [p for p, _ in targets]
