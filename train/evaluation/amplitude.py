"""The paper's terrain claim: the ss skate-straight policy stalls as the sinusoid grows,
while the same policy on the full robot (fs-cs, zero-shot through IK) still moves forward
(the paper: the simple system cannot produce the forces to climb the hills).

``amplitude_sweep`` measures forward speed per amplitude for the ss policy on ss and on
fs-cs in each engine; ``amplitude_claim`` judges the claim from those numbers, or says
they cannot decide it; ``plot_amplitude_sweep`` draws the figure.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from skatesim.backends.engines import engine
from skatesim.train.evaluation.evaluate import evaluate
from skatesim.train.runs.figures import pyplot, save_figure

SYSTEMS = ("ss", "fs-cs")
CLAIM = ("ss policy stalls on steep terrain, the same policy on fs-cs (zero-shot, IK) still moves forward")
PROGRESS_MPS = 0.1  # forward progress: at least this mean speed


def amplitude_sweep(checkpoint, amplitudes, backends=("mujoco", "pybullet"), episodes: int = 10, seed: int = 21,
                    workers: int = 1, overrides: dict[str, dict] | None = None) -> list[dict]:
    """Deterministic skate-straight episodes of the ss policy ``checkpoint`` on ss and on fs-cs
    (IK table) over sinusoid ``amplitudes`` (m, period 2 pi m), per engine: one record each.
    ``overrides`` maps a row's system ("ss", "fs-cs") to EnvConfig fields set on top of its
    episodes' (a variant: {"ss": {"system": "ss-derived"}, "fs-cs": {"reference_slew": "task"}});
    the rows keep the names "ss" and "fs-cs", which the claim reads."""
    unknown = sorted(set(overrides or {}) - set(SYSTEMS))
    if unknown:
        raise ValueError(f"amplitude_sweep: overrides for {', '.join(unknown)}; the rows are {', '.join(SYSTEMS)}")
    rows = []
    for backend in backends:
        for system in SYSTEMS:
            for amp in amplitudes:
                over = {"system": system, "ik_mode": "table", "terrain_amplitude": max(float(amp), 1e-6),
                        "terrain_amplitude_range": None, **(overrides or {}).get(system, {})}
                if engine(backend).wants_worker_processes:
                    over["num_workers"] = workers
                r = evaluate(checkpoint, backend=backend, episodes=episodes, seed=seed, overrides=over)
                # a diverged episode's speed is the blown-up state's: left out, and counted
                speeds = [e["forward_speed_mps"] for e in r["per_episode"] if not e.get("diverged")]
                rows.append({"backend": backend, "system": system, "amplitude": float(amp),
                             "speed": float(np.mean(speeds)) if speeds else None,
                             "speed_std": float(np.std(speeds)) if speeds else None,
                             "episodes": len(speeds), "fell_rate": r["fell_rate"], "diverged": r["diverged"]})
    return rows


def _stderr(row: dict) -> float:
    return row["speed_std"] / math.sqrt(max(row["episodes"] - 1, 1))


def amplitude_claim(rows: list[dict]) -> tuple[str, str]:
    """(measured, verdict) for the claims table. The claim holds if, in every engine, at the
    largest amplitude fs-cs moves forward (>= PROGRESS_MPS) and faster than ss; a difference
    within two standard errors of the episodes cannot decide it."""
    if not rows:
        return "not measured", "pending"
    top = max(r["amplitude"] for r in rows)
    parts, verdicts = [], []
    for backend in dict.fromkeys(r["backend"] for r in rows):
        at = {r["system"]: r for r in rows if r["backend"] == backend and r["amplitude"] == top}
        flat = {r["system"]: r for r in rows if r["backend"] == backend and r["amplitude"] == min(
            x["amplitude"] for x in rows)}
        if set(at) != set(SYSTEMS):
            verdicts.append("pending")
            continue
        ss, fs = at["ss"], at["fs-cs"]
        if any(r["speed"] is None for r in (ss, fs, flat["ss"], flat["fs-cs"])):  # every episode diverged
            verdicts.append("undecided")
            continue
        parts.append(f"{backend}, {top:g} m: ss {ss['speed']:.2f}, fs-cs {fs['speed']:.2f} m/s "
                     f"(flat: ss {flat['ss']['speed']:.2f}, fs-cs {flat['fs-cs']['speed']:.2f})")
        margin = 2 * math.hypot(_stderr(ss), _stderr(fs))
        if fs["speed"] - ss["speed"] > margin and fs["speed"] >= PROGRESS_MPS:
            verdicts.append("yes")
        elif abs(fs["speed"] - ss["speed"]) <= margin or min(ss["episodes"], fs["episodes"]) < 2:
            verdicts.append("undecided")
        else:
            verdicts.append("no")
    verdict = ("yes" if all(v == "yes" for v in verdicts) else "no" if "no" in verdicts
               else "undecided: too few episodes to separate the two" if "undecided" in verdicts else "pending")
    return "; ".join(parts), verdict


def plot_amplitude_sweep(rows: list[dict], path: Path) -> Path:
    """Forward speed against terrain amplitude, one line per system and engine (+- std)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    styles = {"mujoco": "-", "pybullet": "--"}
    colours = {"ss": "tab:blue", "fs-cs": "tab:orange"}
    for backend in dict.fromkeys(r["backend"] for r in rows):
        for system in SYSTEMS:
            pts = sorted((r["amplitude"], r["speed"], r["speed_std"]) for r in rows
                         if r["backend"] == backend and r["system"] == system and r["speed"] is not None)
            if not pts:
                continue
            a, s, e = (np.array(v) for v in zip(*pts))
            ax.plot(a, s, styles.get(backend, ":"), color=colours[system], marker="o",
                    label=f"ss policy on {system}, {backend}")
            ax.fill_between(a, s - e, s + e, color=colours[system], alpha=0.12)
    ax.axhline(0, color="grey", lw=0.5)
    ax.set_xlabel("terrain amplitude (m), period 2 pi m")
    ax.set_ylabel("forward speed (m/s)")
    ax.set_title("ss skate-straight policy on ss and on fs-cs (zero-shot)")
    ax.legend(fontsize=8)
    return save_figure(fig, Path(path), dpi=110)


def amplitude_table(rows: list[dict]) -> list[str]:
    """Markdown table lines of the sweep."""
    out = ["| engine | system | amplitude (m) | forward speed (m/s, mean +- std) | episodes | fell rate | diverged |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        speed = "n/a" if r["speed"] is None else f"{r['speed']:.2f} +- {r['speed_std']:.2f}"
        out.append(f"| {r['backend']} | {r['system']} | {r['amplitude']:g} | {speed} "
                   f"| {r['episodes']} | {r['fell_rate']:.2f} | {r.get('diverged', 0)} |")
    return out
