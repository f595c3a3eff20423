"""Figures as files: matplotlib without a display, each PNG written atomically."""
from __future__ import annotations

import io
from pathlib import Path

from skatesim.train.runs.rundir import atomic_write_bytes


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed); imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    """Lay out ``fig``, write it to ``path`` as PNG atomically (a failed write leaves no
    file and raises an OSError naming the path), and close it."""
    plt = pyplot()
    try:
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)
