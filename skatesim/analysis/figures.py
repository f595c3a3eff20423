"""The figure beside the tracking table: reference and achieved offsets of both systems."""
from __future__ import annotations

import io
from pathlib import Path

from skatesim.analysis.references import AXES, SKATE_NAMES
from skatesim.analysis.tracking import Comparison
from skatesim.atomic import write_all


def plot_comparison(comparison: Comparison, path: str, skate: str = "fr", axes=("y", "phi"),
                    seconds: float | None = None) -> None:
    """One panel per axis for ``skate``: the reference and each system's achieved offset over
    time (the first ``seconds``, default all), then the body's forward position; PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if skate not in SKATE_NAMES:
        raise ValueError(f"plot_comparison: skate '{skate}' must be one of {SKATE_NAMES}")
    s = SKATE_NAMES.index(skate)
    traces = comparison.traces
    t = traces[0].t
    keep = t <= (seconds if seconds is not None else t[-1])
    fig, panels = plt.subplots(len(axes) + 1, 1, figsize=(8, 2.2 * (len(axes) + 1)), sharex=True)
    for p, ax in zip(panels, axes):
        k = AXES.index(ax)
        p.plot(t[keep], traces[0].reference[keep, s, k], "k--", lw=1, label="reference")
        for tr in traces:
            p.plot(t[keep], tr.achieved[keep, s, k], lw=1, label=tr.system)
        p.set_ylabel(f"{skate} {ax} ({'rad' if ax == 'phi' else 'm'})")
    for tr in traces:
        panels[-1].plot(t[keep], tr.base_pos[keep, 0], lw=1, label=tr.system)
    panels[-1].set_ylabel("body x (m)")
    panels[-1].set_xlabel("time (s)")
    panels[0].legend(loc="upper right", fontsize=7, ncol=3)
    fig.suptitle(f"'{comparison.references}' in {comparison.backend}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    write_all({Path(path): buf.getvalue()})
