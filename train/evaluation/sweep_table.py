"""A sweep's table, written by the driver: ``sweep.csv``, ``sweep.json``, ``sweep.md`` and the
heat map ``sweep.png``, each atomically. Every row carries its diverged episodes and their
reasons; the markdown table's first line counts the failed cells and the cells with divergences,
so a partly failed or partly exploded sweep says so where it is read."""
from __future__ import annotations

import csv
import io
import json
import math
import sys
from pathlib import Path

from skatesim.train.evaluation.results import Record
from skatesim.train.evaluation.knobs import KNOBS, METRICS
from skatesim.train.runs.figures import pyplot

from skatesim.atomic import write_all

CSV_FIELDS = ("policy", "trained_on", "evaluated_on", "knob", "value") + METRICS + ("error",)


def reasons_text(reasons: dict | None) -> str:
    """``{"base speed": 2, "the engine reset it": 1}`` as ``base speed: 2; the engine reset it: 1``."""
    return "; ".join(f"{k}: {n}" for k, n in (reasons or {}).items())


def failure_line(records: list[Record]) -> str:
    """``N of M cells failed`` (empty when none did)."""
    failed = sum("error" in r.metrics for r in records)
    return f"{failed} of {len(records)} cells failed" if failed else ""


def check_failures(records: list[Record], table: Path) -> None:
    """A sweep in which every cell failed is an error (raised, naming the first cell's error and
    the table); one in which some failed says how many on stderr."""
    failed = failure_line(records)
    if failed and all("error" in r.metrics for r in records):
        raise ValueError(f"{failed} (first: {' '.join(str(records[0].metrics['error']).split())}); table: {table}")
    if failed:
        print(f"skatesim sweep: {failed}; see {table}", file=sys.stderr)


def _csv(records: list[Record]) -> bytes:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in records:
        m = {k: r.metrics.get(k, "") for k in METRICS + ("error",)}
        m["divergence_reasons"] = reasons_text(r.metrics.get("divergence_reasons"))
        m["mean_forward_speed_mps"] = "" if m["mean_forward_speed_mps"] is None else m["mean_forward_speed_mps"]
        w.writerow({"policy": r.policy, "trained_on": r.trained_on, "evaluated_on": r.evaluated_on, "knob": r.knob,
                    "value": r.value, **m})
    return buf.getvalue().encode()


def _number(v, fmt: str = ".2f") -> str:
    return "-" if v is None else format(v, fmt)


def sweep_markdown(records: list[Record]) -> str:
    """The table as markdown: a row per cell; a cell with diverged episodes says how many and
    why, its speed taken over the others (``-`` when every episode diverged)."""
    diverged = sum(1 for r in records if r.metrics.get("diverged"))
    head = [f"{len(records)} cells", failure_line(records) or "none failed",
            f"{diverged} with diverged episodes" if diverged else "no divergences"]
    columns = ("policy", "trained on", "evaluated on", "knob", "value", "episodes", "mean return",
               "forward speed (m/s)", "fell rate", "success rate", "diverged", "note")
    lines = [", ".join(head) + ".", "", "| " + " | ".join(columns) + " |", "| --- " * len(columns) + "|"]
    for r in records:
        m = r.metrics
        knob = "" if r.knob is None else r.knob
        value = "" if r.value is None else f"{r.value:g}"
        if "error" in m:
            note = "failed: " + " ".join(str(m["error"]).split())
            cells = ["", "", "", "", "", ""]
        else:
            n = m.get("diverged", 0)
            rest = "no speed" if n == m["episodes"] else "speed over the others"
            note = f"{n} of {m['episodes']} episodes diverged ({reasons_text(m.get('divergence_reasons'))}); {rest}" \
                if n else ""
            cells = [str(m["episodes"]), _number(m.get("mean_return")), _number(m.get("mean_forward_speed_mps")),
                     _number(m.get("fell_rate")), _number(m.get("success_rate")), str(n)]
        lines.append(f"| {r.policy} | {r.trained_on} | {r.evaluated_on} | {knob} | {value} | " + " | ".join(cells)
                     + f" | {note} |")
    return "\n".join(lines) + "\n"


def write_sweep(out, records: list[Record]) -> dict[str, Path]:
    """``out/sweep.csv``, ``sweep.json``, ``sweep.md`` and the heat map ``sweep.png``, written together:
    all four or none (a failed write, a full disk, leaves ``out`` as it was and names the path)."""
    out = Path(out)
    paths = {"csv": out / "sweep.csv", "json": out / "sweep.json", "md": out / "sweep.md", "png": out / "sweep.png"}
    write_all({paths["csv"]: _csv(records),
               paths["json"]: json.dumps([r.to_dict() for r in records], indent=1).encode(),
               paths["md"]: sweep_markdown(records).encode(), paths["png"]: heat_map(records)})
    return paths


def _cell_text(r: Record, value: float) -> str:
    if "error" in r.metrics:
        return "error"
    text = "" if math.isnan(value) else f"{value:.2f}"
    n = r.metrics.get("diverged")
    return f"{text}\n{n} diverged" if n else text


def heat_map(records: list[Record]) -> bytes:
    """PNG bytes: per knob, (policy, engine) rows x knob values, coloured by speed and, for
    skate-to-goal policies, success rate; failed cells and diverged episodes are marked."""
    import numpy as np

    plt = pyplot()
    knobs = list(dict.fromkeys(r.knob for r in records))
    metrics = [m for m in ("mean_forward_speed_mps", "success_rate") if any(m in r.metrics for r in records)]
    metrics = metrics or ["mean_forward_speed_mps"]
    fig, axes = plt.subplots(len(knobs), len(metrics), squeeze=False,
                             figsize=(4 + 1.2 * len(metrics) * 3, 1.5 + 2.5 * len(knobs)))
    for row, knob in enumerate(knobs):
        rs = [r for r in records if r.knob == knob]
        ylabels = list(dict.fromkeys(f"{r.policy} on {r.evaluated_on}" for r in rs))
        values = sorted({r.value for r in rs}, key=lambda v: -math.inf if v is None else v)
        for col, metric in enumerate(metrics):
            ax = axes[row, col]
            M = np.full((len(ylabels), len(values)), np.nan)
            for r in rs:
                v = r.metrics.get(metric)
                if v is not None:
                    M[ylabels.index(f"{r.policy} on {r.evaluated_on}"), values.index(r.value)] = v
            im = ax.imshow(M, cmap="viridis", aspect="auto")
            for r in rs:
                i, j = ylabels.index(f"{r.policy} on {r.evaluated_on}"), values.index(r.value)
                ax.text(j, i, _cell_text(r, M[i, j]), ha="center", va="center", color="w", fontsize=8)
            ax.set_xticks(range(len(values)), ["-" if v is None else f"{v:g}" for v in values])
            ax.set_yticks(range(len(ylabels)), ylabels, fontsize=8)
            ax.set_xlabel(KNOBS[knob].label if knob in KNOBS else "no knob")
            ax.set_title(metric)
            fig.colorbar(im, ax=ax)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()
