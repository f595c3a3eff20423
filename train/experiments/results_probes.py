"""The diagnostic results folders' tables and figures (400 fresh terrains; best-of-4's seed 1 on
another machine), rebuilt from each folder's results.json. That JSON is derived from raw evaluations
and runs that are not committed; these functions turn it into results.md and the PNGs."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from skatesim.train.experiments.results_best_of import BAR, COLS, fig_beside_best_of_4
from skatesim.train.experiments.results_files import read_json, write_lines, write_png
from skatesim.train.report.evidence import off_terrain_note
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS
from skatesim.train.runs.figures import pyplot

POLICIES_400 = {"seed0": "seed 0 (`wide-staged-long-averaged-best-of-4_s0`, trained again)",
                "seed1": "seed 1 (`wide-staged-long-averaged_s1`, trained again)",
                "seed2": "seed 2 (`goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3`, shipped)"}
NEAR_MISS = "A near miss came within two success radii (0.4 m) of the goal but never inside its circle"


def heldout_400(folder: Path) -> list[Path]:
    """Best-of-4's three policies on 400 fresh terrains beside their counts on the 100 held-out ones."""
    d = read_json(folder / "results.json")
    rows, shared = d["rows"], d["failed_terrains"]
    lines = ["# 400 fresh terrains against the 100 held-out ones (sampled, evaluation seed 0)", "",
             "| policy | engine | held-out (of 100) | fresh (of 400) | rate, 95 % interval | P(>= 95 of 100) | "
             "by amplitude quartile | failures: fell / past / short / beside; near misses |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        f = r["failures"]
        quart = " / ".join(f"{k}/{m}" for k, m in r["by_amplitude_quartile"])
        lines.append(f"| {POLICIES_400[r['policy']]} | {r['engine']} | {r['heldout_100']} | {r['successes_400']} | "
                     f"{100 * r['rate']:.1f} % ({100 * r['wilson95'][0]:.1f}-{100 * r['wilson95'][1]:.1f}) | "
                     f"{r['chance_of_95_on_100']:.2f} | {quart} | "
                     f"{f['fell']}{off_terrain_note(f)} / {f['past']} / {f['short']} / {f['beside']}; {f['near_miss']} |")
    lines += [""] + [f"- {POLICIES_400[p]} fails {c['in_any_engine']} of the 400 terrains in at least one engine and "
                     f"{c['in_every_engine']} in every one." for p, c in shared.items()]
    lines += ["", f"{NEAR_MISS}; 'off the terrain' counts failures that ended beyond the height field's edge.", "",
              "P(>= 95 of 100) is the chance that a policy with the 400-terrain rate scores at least 95 on a new "
              "draw of 100 terrains (binomial)."]
    fig, ax = pyplot().subplots(figsize=(8.5, 3.6))
    for i, r in enumerate(rows):
        lo, hi = r["wilson95"]
        ax.errorbar(i, 100 * r["rate"], yerr=[[100 * (r["rate"] - lo)], [100 * (hi - r["rate"])]], fmt="o",
                    color="C0", capsize=4, label="400 fresh terrains, 95 % interval" if i == 0 else None)
        ax.plot(i, r["heldout_100"], "s", color="C1", label="100 held-out terrains" if i == 0 else None)
    ax.axhline(BAR, color="k", lw=0.8, ls="--", label="the bar (95)")
    ax.set_xticks(range(len(rows)), [f"{r['policy']}\n{r['engine']}" for r in rows])
    ax.set_ylabel("successes (%)")
    ax.set_ylim(85, 100.5)
    ax.set_title("Sampled successes: 400 fresh terrains vs the 100 held-out")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return [write_lines(folder / "results.md", lines), write_png(fig, folder / "results.png")]


def _seed1_first_stages(d: dict) -> list[str]:
    names, chosen, val = d["candidates"], d["chosen"], d["validation"]["this_machine"]
    documented, doc_held = d["validation"]["documented"], d["first_stages_heldout"]["documented"]
    held_first, first = d["first_stages_heldout"]["this_machine"], d["first_stages"]
    lines = [f"# `{d['recipe']}`, training seed 1, the whole recipe again on another machine", "",
             f"This machine: {first[chosen]['cpu']}. The documented runs' machines recorded only \"AMD EPYC\".", "",
             "The four first-stage candidates on the 100 validation terrains (MuJoCo, sampled):", "",
             "| candidate | validation, documented | validation, this machine | held-out, documented (MuJoCo) | held-out, "
             "this machine | training success here (last 100 episodes) | wall-clock here |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {x}{' (chosen here)' if x == chosen else ''} | {documented[x]} | {val[x]} | "
              f"{doc_held.get(x, 'not recorded')} | {', '.join(f'{e} {k}' for e, k in held_first[x].items()) or 'not run'} | "
              f"{first[x]['training_success_last']:.2f} | {first[x]['wall_clock_s']:,} s |" for x in names]
    doc = d["policies"][0]
    lines += ["", f"The documented choice was {doc['from']} ({doc['validation_of_start']} on validation). The "
              "wall-clocks here are of three candidates trained at once on two cores (wide_s1: session 29's, alone on "
              "a core)."]
    return lines


def best_of_4_seed1_again(folder: Path) -> list[Path]:
    """Best-of-4's whole recipe for training seed 1, run again on another machine."""
    d = read_json(folder / "results.json")
    rows, t, second_val = d["policies"], d["second_stage_training"], d["second_stage_validation"]
    lines = _seed1_first_stages(d)
    lines += ["", "Seed 1's final policies on the 100 held-out terrains (terrain seed 10000, evaluation seed 0):", "",
              "| policy | first stage (its validation) | " + " | ".join(label for _, label in SEED_ENGINE_COLUMNS) + " |",
              "| --- | --- |" + " --- |" * len(COLS)]
    lines += [f"| {r['policy']} | {r['from']} ({r['validation_of_start']}) | " + " | ".join(str(r[k]) for k in COLS)
              + " |" for r in rows]
    lines += ["", f"The second stage: {t['env_steps']:,} env steps in {t['wall_clock_s']:,} s; its training success "
              f"(the last 100 finished episodes) stayed between {t['training_success_min']:.2f} and "
              f"{t['training_success_max']:.2f}."]
    lines += ["", "How the recipe's choice here fails on the held-out terrains (sampled):", "",
              "| engine | failures | timed out | fell (off the terrain) | stopped past / short / beside | near misses | "
              "success speed (m/s) |", "| --- | --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {f['engine']} | {f['failures']} | {f['timed_out']} | {f['fell']}{off_terrain_note(f)} | {f['past']} / "
              f"{f['short']} / {f['beside']} | {f['near_miss']} | {f['success_speed_mps']:.3f} |"
              for f in d["how_it_fails"]]
    lines += ["", f"{NEAR_MISS}."]
    lines += ["", "Successes per held-out amplitude quartile (MuJoCo, sampled): "
              + " / ".join(map(str, d["by_amplitude_quartile"])) + "."]
    if second_val:
        lines += ["", "The second stage on the validation terrains (MuJoCo, sampled): "
                  + "; ".join(f"{'its final policy (the averaged weights)' if k == 'final' else 'its last checkpoint'} "
                              f"{n}" for k, n in second_val.items())
                  + f", against its first stage's {d['validation']['this_machine'][d['chosen']]}."]
    names, documented, val = d["candidates"], d["validation"]["documented"], d["validation"]["this_machine"]
    fig, ax = pyplot().subplots(figsize=(6, 3.4))
    x = np.arange(len(names))
    ax.bar(x - 0.2, [documented[n] for n in names], 0.4, label="documented runs")
    ax.bar(x + 0.2, [val[n] for n in names], 0.4, label="this machine")
    ax.set_xticks(x, names)
    ax.set_ylim(0, 101)
    ax.set_ylabel("successes / 100 validation terrains")
    ax.set_title("best-of-4's seed-1 first stages, the same config and seed on two machines", fontsize=9)
    ax.legend(fontsize=7, loc="upper center")
    fig.tight_layout()
    again = {"seed": d["seed"], **rows[-1], "best_of_4": {k: rows[0][k] for k in COLS}}
    fig_beside_best_of_4([again], "the recipe again, on this machine",
                         "Best-of-4's seed 1: documented, and the whole recipe again on another machine",
                         folder / "vs_best_of_4.png", base_label="documented")
    return [write_lines(folder / "results.md", lines), write_png(fig, folder / "first_stages.png"),
            folder / "vs_best_of_4.png"]
