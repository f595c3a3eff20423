"""A run directory held by one process at a time, and files written whole or not at all.

``hold_run_dir`` takes an advisory ``fcntl.flock`` on ``DIR/.lock`` (the OS
drops it when the process dies, however it dies), records the holder's PID in
it, and removes the temporary files a killed writer left behind. Every file
of a run is written by :func:`atomic_write_bytes`: a temporary file in the same
folder, fsynced, then ``os.replace``; a failed write removes its temporary and
says which path and errno.
"""
from __future__ import annotations

import errno
import fcntl
import io
import os
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

LOCK_NAME = ".lock"
TMP_SUFFIX = ".tmp"


class RunDirLocked(RuntimeError):
    """Another live process holds this run directory."""


def _tmp_name(path: Path) -> Path:
    # process and thread: two writers of one file never share a temporary
    return path.with_name(f".{path.name}.{os.getpid()}-{threading.get_native_id()}{TMP_SUFFIX}")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole (temporary file + fsync + rename) or raise
    an OSError naming ``path``; the temporary file never outlives a failure."""
    path = Path(path)
    tmp = _tmp_name(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OSError(e.errno, e.strerror or os.strerror(e.errno or 0), str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_torch_save(obj, path: Path) -> None:
    """``torch.save`` through :func:`atomic_write_bytes`."""
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def remove_stale_temps(folder: Path) -> list[Path]:
    """Delete the temporary files (``.NAME.PID.tmp``) that killed writers left in
    ``folder`` and its subfolders; call only while holding the folder's lock."""
    removed = []
    for p in Path(folder).rglob(f".*{TMP_SUFFIX}"):
        if p.is_file():
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


@contextmanager
def hold_run_dir(run_dir: Path, what: str = "run directory", wait_s: float = 0.0) -> Iterator[Path]:
    """Hold ``run_dir`` for this process (creating it) until the block ends.
    A second holder gets :class:`RunDirLocked` naming the first one's PID
    (after trying for ``wait_s`` seconds)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    lock_path = run_dir / LOCK_NAME
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    deadline = time.monotonic() + wait_s
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError as e:
                if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
            if time.monotonic() >= deadline:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
                raise RunDirLocked(f"{what} '{run_dir}' is in use by process {holder} (lock {lock_path}); "
                                   "wait for it to finish or choose another --out")
            time.sleep(0.2)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        remove_stale_temps(run_dir)
        yield run_dir
    finally:
        os.close(fd)  # releases the lock


@contextmanager
def every(period_s: float, action) -> Iterator[None]:
    """Call ``action()`` every ``period_s`` seconds on a daemon thread while the block runs."""
    stop = threading.Event()

    def loop():
        while not stop.wait(period_s):
            action()
    t = threading.Thread(target=loop, daemon=True)
    t.start()
    try:
        yield
    finally:
        stop.set()
        t.join()
