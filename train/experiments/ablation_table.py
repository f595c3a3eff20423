"""The ablation's table: one row per recipe (held-out successes per seed and engine, their
spread, failures by kind, amplitude quartiles, training cost), and its markdown and figure."""
from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from skatesim.train.evaluation.sweep import Cell
from skatesim.train.experiments.ablation_plan import (AMPLITUDE_EDGES, VALIDATION_TERRAIN_SEED, AblationConfig,
                                                      candidate_runs, chosen_runs, second_stage_runs)
from skatesim.train.experiments.presets import HELDOUT_EVAL_SEED, goal_env_config
from skatesim.train.experiments.recipes import RECIPES
from skatesim.train.report.evidence import NEAR_MISS_RADII, failure_breakdown, off_terrain_note, successes_by_bin
from skatesim.train.runs.figures import pyplot, save_figure

def _spread(values: list[float]) -> dict:
    return {"mean": float(np.mean(values)), "std": float(np.std(values)), "per_seed": list(values)}


def ablation_table(ac: AblationConfig, summaries: dict[str, dict], cells: list[Cell], records, gait: dict,
                   amplitudes, first_stages: dict[str, list[dict]] | None = None,
                   second_stages: dict[str, list[dict]] | None = None) -> dict:
    """The table (a JSON-ready dict): one row per variant from its runs' training summaries (by
    run name) and the records of its evaluation ``cells``, the gait's row (its evaluation
    summary), and how many of the paper recipe's seeds beat the gait; ``amplitudes`` are the
    held-out terrains'; ``first_stages`` and ``second_stages`` the choices of
    ``choose_first_stages`` and ``choose_second_stages``."""
    first_stages, second_stages = first_stages or {}, second_stages or {}
    goal_cfg = goal_env_config(ac.reproduce_config(), ac.train_engine)
    by = {(r.policy, r.evaluated_on, c.stochastic): r.metrics for c, r in zip(cells, records)}
    chosen = chosen_runs(ac, second_stages)
    rows = []
    for variant in ac.variants:
        names = [chosen[(variant, s)] for s in ac.seeds]
        start = RECIPES[variant].start_from  # a second stage costs its first stage too (every candidate)

        def spent(field: str, n: str, seed: int) -> float:  # every candidate of both stages
            runs = (second_stage_runs(variant, seed) + candidate_runs(variant, seed)) if start else [n]
            return sum(float(summaries[r][field]) for r in runs)
        home = [by[(n, ac.train_engine, True)] for n in names]
        det = [by[(n, ac.train_engine, False)] for n in names]
        bins = [successes_by_bin(m["per_episode"], amplitudes, AMPLITUDE_EDGES) for m in home]
        fails = [failure_breakdown(m["per_episode"], goal_cfg) for m in home]
        rows.append({
            "variant": variant, "description": RECIPES[variant].description, "seeds": list(ac.seeds),
            "stochastic": _spread([m["successes"] for m in home]),
            "deterministic": _spread([m["successes"] for m in det]),
            "mean_return_stochastic": [m["mean_return"] for m in home],
            "by_amplitude_quartile": [
                {"amplitude": [AMPLITUDE_EDGES[b], AMPLITUDE_EDGES[b + 1]], "terrains": bins[0][b][1],
                 **_spread([s[b][0] for s in bins])} for b in range(len(AMPLITUDE_EDGES) - 1)],
            "failures": {k: None if any(f[k] is None for f in fails) else int(sum(f[k] for f in fails))
                         for k in fails[0]},  # summed over seeds (None: not recorded for some seed)
            "other_engines": {e: _spread([by[(n, e, True)]["successes"] for n in names])
                              for e in ac.backends[1:]},
            "train_steps": _spread([int(spent("env_steps", n, s)) for n, s in zip(names, ac.seeds)]),
            "train_wall_clock_s": _spread([spent("wall_clock_s", n, s) for n, s in zip(names, ac.seeds)]),
            "starts_from": start,
            "first_stages": first_stages.get(variant),
            "second_stages": second_stages.get(variant),
            "seeds_beating_gait": sum(m["successes"] > gait["successes"] for m in home),
        })
    paper = next((r for r in rows if r["variant"] == "paper"), None)
    return {"config": asdict(ac), "command": ac.command(), "terrains": ac.terrains,
            "heldout": {"terrain_seed": ac.reproduce_config().goal_terrain_seed, "amplitude": [0.0, 0.2],
                        "friction": [0.5, 1.0], "eval_seed": HELDOUT_EVAL_SEED},
            "gait": {"successes": gait["successes"], "by_amplitude_quartile": [
                k for k, _ in successes_by_bin(gait["per_episode"], amplitudes, AMPLITUDE_EDGES)]},
            "paper_seeds_beating_gait": None if paper is None else paper["seeds_beating_gait"],
            "rows": rows}


def _pm(s: dict, digits: int = 1) -> str:
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} ({', '.join(f'{x:g}' for x in s['per_seed'])})"


def ablation_markdown(table: dict) -> str:
    """``ablation.md``: the table with what each column means."""
    n, rows = table["terrains"], table["rows"]
    others = list(rows[0]["other_engines"]) if rows else []
    head = (["variant", f"stochastic /{n}", f"deterministic /{n}", "by amplitude quartile (stochastic)",
             "failures: fell / timed out; where they stopped (past, short, beside)",
             f"near misses (within {NEAR_MISS_RADII} radii)"]
            + [f"{e} /{n}" for e in others] + ["train steps", "wall-clock (s)"])
    L = ["# Ablation: recipes on the held-out terrains", "",
         f"Every variant trained skate-to-goal on fs-cs in {table['config']['backends'][0]} with seeds "
         f"{', '.join(map(str, table['config']['seeds']))}, and evaluated on the same {n} held-out terrains "
         f"(terrain seed {table['heldout']['terrain_seed']}, amplitude [0, 0.2] m, mu [0.5, 1]). Successes are "
         "mean ± std over seeds, then each seed; quartiles and failures are from the sampled policy in the "
         "training engine (failures summed over seeds; past, short and beside say where every failure, fallen or "
         "timed out, stopped relative to the goal circle; 'off the terrain' counts those that ended beyond the height "
         f"field's edge, most of them falls after skating off it; a near miss came within {NEAR_MISS_RADII} success radii "
         "of the goal but never inside the circle). A second stage's train steps and wall-clock include "
         "its first stage's. 'perceptive' observes terrain heights: the paper's policy is blind.", "",
         f"Made by `{table['command']}`.", "",
         "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        f = r["failures"]
        quart = " / ".join(f"{q['mean']:.1f}/{q['terrains']}" for q in r["by_amplitude_quartile"])
        cells = [r["variant"], _pm(r["stochastic"]), _pm(r["deterministic"]), quart,
                 f"{f['fell']}{off_terrain_note(f)} / {f['timed_out']}"
                 + (f" / {f['diverged']} diverged" if f.get("diverged") else "")
                 + f"; {f['past']}, {f['short']}, {f['beside']}",
                 "n/a" if f.get("near_miss") is None else str(f["near_miss"])]
        cells += [_pm(r["other_engines"][e]) for e in others]
        cells += [f"{r['train_steps']['mean']:,.0f}", f"{r['train_wall_clock_s']['mean']:,.0f}"]
        L.append("| " + " | ".join(cells) + " |")
    g = table["gait"]
    L += ["", f"Open-loop gait on the same terrains: {g['successes']}/{n} "
          f"(by quartile {' / '.join(map(str, g['by_amplitude_quartile']))})."]
    if table["paper_seeds_beating_gait"] is not None:
        L.append(f"Seeds of the paper's recipe that beat the gait (sampled): {table['paper_seeds_beating_gait']} "
                 f"of {len(table['config']['seeds'])}.")
    for r in rows:
        if r.get("first_stages"):
            L.append(f"`{r['variant']}` continued, per seed, the first stage with the most validation successes "
                     f"(sampled, terrain seed {VALIDATION_TERRAIN_SEED}): " + "; ".join(
                         f"seed {c['seed']}: {c['chosen']} ("
                         + " vs ".join(f"{n} {k}" for n, k in zip(c["candidates"], c["validation_successes"])) + ")"
                         for c in r["first_stages"]) + ".")
    for r in rows:
        if r.get("second_stages"):
            L.append(f"`{r['variant']}` kept, per seed, the second stage whose fewest validation successes in "
                     f"any engine ({', '.join(table['config']['backends'])}) were the most: " + "; ".join(
                         f"seed {c['seed']}: {c['chosen']} (" + " vs ".join(
                             f"{n} {'/'.join(str(c['validation_successes'][e][k]) for e in c['validation_successes'])}"
                             for k, n in enumerate(c["candidates"])) + ")" for c in r["second_stages"]) + ".")
    L += ["", "Variants:", ""] + [f"- `{r['variant']}`: {r['description']}" for r in rows]
    return "\n".join(L) + "\n"


def ablation_figure(table: dict, out: Path) -> str:
    """``ablation.png``: successes per variant (mean, std, each seed) per evaluation, and the gait."""
    plt = pyplot()
    rows = table["rows"]
    series = [("stochastic", lambda r: r["stochastic"]), ("deterministic", lambda r: r["deterministic"])]
    series += [(f"{e} (stochastic)", lambda r, e=e: r["other_engines"][e]) for e in rows[0]["other_engines"]]
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(rows) + 2), 3.8))
    w = 0.8 / len(series)
    for k, (label, get) in enumerate(series):
        x = np.arange(len(rows)) + (k - (len(series) - 1) / 2) * w
        ax.bar(x, [get(r)["mean"] for r in rows], w, yerr=[get(r)["std"] for r in rows], label=label, capsize=3)
        for xi, r in zip(x, rows):
            ax.plot([xi] * len(get(r)["per_seed"]), get(r)["per_seed"], "k.", ms=4)
    ax.axhline(table["gait"]["successes"], color="grey", ls="--", label="open-loop gait")
    names = [r["variant"] for r in rows]
    slanted = max(map(len, names)) * len(rows) > 60  # long names side by side would overlap
    ax.set_xticks(np.arange(len(rows)), names, rotation=15 if slanted else 0, ha="right" if slanted else "center",
                  fontsize=8 if slanted else None)
    ax.set_ylabel(f"successes / {table['terrains']} held-out terrains")
    ax.set_ylim(0, table["terrains"] * 1.05)
    ax.legend(fontsize=7)
    save_figure(fig, Path(out) / "ablation.png")
    return "ablation.png"
