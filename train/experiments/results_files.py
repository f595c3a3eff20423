"""Reading a results folder's data and writing its tables and figures: every write atomic, every
figure's PNG bytes the same on each rebuild (matplotlib's output is deterministic for one version)."""
from __future__ import annotations

import io
import json
from pathlib import Path

from skatesim.train.runs.figures import pyplot
from skatesim.train.runs.rundir import atomic_write_bytes


def read_json(path: Path) -> dict:
    """A committed data file; a missing one is named in the error, not a bare traceback."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"missing {path} (a results folder's data file)")
    return json.loads(path.read_text())


def write_json(path: Path, data) -> Path:
    """``data`` as the folders' JSON files are laid out (indent 1, a final newline)."""
    atomic_write_bytes(Path(path), (json.dumps(data, indent=1) + "\n").encode())
    return Path(path)


def write_lines(path: Path, lines: list[str]) -> Path:
    """A markdown file of ``lines`` with a final newline."""
    atomic_write_bytes(Path(path), ("\n".join(lines) + "\n").encode())
    return Path(path)


def write_png(fig, path: Path, dpi: int = 120) -> Path:
    """``fig`` as laid out by its maker (no second tight_layout: some use a rect), written and closed."""
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        pyplot().close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)


def seed_of(run: str) -> int:
    """The training seed in a run name ``NAME_sS`` (``wide_s1000`` -> 1000)."""
    return int(run.rsplit("_s", 1)[1])
