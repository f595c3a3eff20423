"""The best-of-n results folders' tables and figures, rebuilt from each folder's results.json.

results.json itself is derived from raw `skatesim eval --json` outputs that are not committed (the
folder's README says which); these functions turn that data into results.md and the PNGs."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from skatesim.train.experiments.results_files import (
    read_json,
    seed_of,
    write_lines,
    write_png,
)
from skatesim.train.report.evidence import off_terrain_note
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines
from skatesim.train.runs.figures import pyplot

COLS = tuple(c for c, _ in SEED_ENGINE_COLUMNS)
BAR = 95  # the successes of 100 in every engine and seed


def beside_table(title: str, note: str, column: str, seeds: list[dict], cell) -> list[str]:
    """Per seed, ``cell(row)`` under ``column``, then each engine's count with best-of-4's (the row's
    ``best_of_4``) in brackets, and a mean row."""
    lines = [title, "", note, "", f"| seed | {column} | " + " | ".join(label for _, label in SEED_ENGINE_COLUMNS) + " |",
             "| --- | --- |" + " --- |" * len(COLS)]
    lines += [f"| {r['seed']} | {cell(r)} | " + " | ".join(f"{r[k]} ({r['best_of_4'][k]})" for k in COLS) + " |"
              for r in seeds]
    lines.append("| mean | | " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f} "
                                            f"({np.mean([r['best_of_4'][k] for r in seeds]):.1f})" for k in COLS) + " |")
    return lines


def fail_table(fails: list[dict], key: str, what: str) -> list[str]:
    """Per cell (rows with seed, engine, ``key`` and ``best_of_4``), how the sampled held-out episodes fail,
    beside best-of-4's, and a totals row."""
    lines = ["", f"How the sampled held-out episodes fail ({what} / best-of-4), and how fast the successes skate:", "",
             "| seed | engine | failures | timed out | fell (off the terrain) | success speed (m/s) | speed change |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for c in fails:
        a, b = c[key], c["best_of_4"]
        lines.append(f"| {c['seed']} | {c['engine']} | {a['failures']} / {b['failures']} | {a['timed_out']} / "
                     f"{b['timed_out']} | {a['fell']}{off_terrain_note(a)} / {b['fell']}{off_terrain_note(b)} | "
                     f"{a['success_speed_mps']:.3f} / {b['success_speed_mps']:.3f} | "
                     f"{100 * (a['success_speed_mps'] / b['success_speed_mps'] - 1):+.1f} % |")
    tot = {k: [sum(c[w][k] for c in fails) for w in (key, "best_of_4")] for k in ("failures", "timed_out", "fell")}
    lines.append(f"| all | | {tot['failures'][0]} / {tot['failures'][1]} | {tot['timed_out'][0]} / "
                 f"{tot['timed_out'][1]} | {tot['fell'][0]} / {tot['fell'][1]} | | |")
    return lines


def fig_beside_best_of_4(seeds: list[dict], label: str, title: str, path: Path,
                         base_label: str = "best-of-4 (nominal second stage)") -> Path:
    """Each seed's held-out cells beside best-of-4's (its row's ``best_of_4``)."""
    fig, ax = pyplot().subplots(figsize=(8, 3.8))
    labels = [f"seed {r['seed']}\n{name.split(' (')[0]}{' det.' if k == 'deterministic' else ''}"
              for r in seeds for k, name in SEED_ENGINE_COLUMNS]
    x = np.arange(len(labels))
    ax.bar(x - 0.2, [r["best_of_4"][k] for r in seeds for k in COLS], 0.4, label=base_label)
    ax.bar(x + 0.2, [r[k] for r in seeds for k in COLS], 0.4, label=label)
    ax.axhline(BAR, color="k", ls="--", lw=1, label=f"issue's bar ({BAR})")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(70, 101)
    ax.set_ylabel("successes / 100 held-out terrains")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return write_png(fig, path)


def _mean_row(blanks: int, seeds: list[dict]) -> str:
    return "| mean |" + " |" * blanks + " " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f}" for k in COLS) + " |"


def best_of_2(folder: Path) -> list[Path]:
    """`wide-staged-long-averaged-best-of-2`: each seed's first stage chosen of two on validation."""
    d = read_json(folder / "results.json")
    recipe, choices, seeds = d["recipe"], d["choices"], d["seeds"]
    firsts = d["first_stages_heldout_reproduced"]
    lines = [f"# `{recipe}`: held-out successes per seed (100 terrains, seed 10000)", "",
             "| seed | first stage (validation: own vs candidate) | second stage | MuJoCo | deterministic | PyBullet | "
             "Warp (CPU) |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for c, r in zip(choices, seeds):
        lines.append(f"| {r['seed']} | {c['chosen']} ({c['validation_successes'][0]} vs {c['validation_successes'][1]}) | "
                     f"{r['trained']} | " + " | ".join(str(r[k]) for k in COLS) + " |")
    lines.append(_mean_row(2, seeds))
    lines += ["", "The retrained `wide` first stages give " + " / ".join(map(str, firsts.values()))
              + " on the held-out terrains (MuJoCo, sampled), the same as session 19's."]
    fig_seed_engines(seeds, recipe, folder)
    return [write_lines(folder / "results.md", lines), folder / "results.png"]


def best_of_n(folder: Path) -> list[Path]:
    """`wide-staged-long-averaged-best-of-N` for N >= 3: each seed's first stage chosen of N, the newest
    candidates' held-out counts below the table."""
    d = read_json(folder / "results.json")
    recipe, choices, seeds = d["recipe"], d["choices"], d["seeds"]
    val, heldout_first = d["validation"]["successes"], d["new_first_stages_heldout"]
    offsets = [seed_of(x) for x in choices[0]["candidates"][1:]]
    cands = " / ".join(["s"] + [f"s + {c}" for c in offsets])
    lines = [f"# `{recipe}`: held-out successes per seed (100 terrains, seed 10000)", "",
             f"| seed | validation ({cands}) | continued | second stage | MuJoCo | deterministic | PyBullet | "
             "Warp (CPU) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c, r in zip(choices, seeds):
        lines.append(f"| {r['seed']} | {' / '.join(map(str, c['validation_successes']))} | {c['chosen']} | "
                     f"{r['trained']} | " + " | ".join(str(r[k]) for k in COLS) + " |")
    lines.append(_mean_row(3, seeds))
    newest = ", ".join(str(seed_of(c["candidates"][-1])) for c in choices)
    lines += ["", f"The three new `wide` first stages (seeds {newest}) give "
              + " / ".join(map(str, heldout_first.values())) + " on the held-out terrains (MuJoCo, sampled) and "
              + " / ".join(str(val[x]) for x in heldout_first) + " on validation."]
    fig_seed_engines(seeds, recipe, folder)
    return [write_lines(folder / "results.md", lines), folder / "results.png"]


def best_of_4x2(folder: Path) -> list[Path]:
    """`wide-staged-long-averaged-best-of-4x2`: best-of-4's first stages, each seed's second stage the
    better of two by its worst engine on validation."""
    d = read_json(folder / "results.json")
    recipe, choices, seeds, engines = d["recipe"], d["second_stage_choices"], d["seeds"], d["validation"]["engines"]
    lines = [f"# `{recipe}`: held-out successes per seed (100 terrains, seed 10000)", "",
             "| seed | first stage | validation of s (MuJoCo / PyBullet / Warp) | of s + 1000 | kept | second stage | "
             "MuJoCo | deterministic | PyBullet | Warp (CPU) |", "| --- |" + " --- |" * 9]
    for c, r in zip(choices, seeds):
        val = [" / ".join(str(c["validation_successes"][e][k]) for e in engines) for k in range(len(c["candidates"]))]
        lines.append(f"| {r['seed']} | {c['first_stage']} | {' | '.join(val)} | {c['chosen']} | {r['trained']} | "
                     + " | ".join(str(r[k]) for k in COLS) + " |")
    lines.append(_mean_row(5, seeds))
    lines += ["", "Each seed keeps the second stage whose fewest validation successes in the three engines are the "
              "most (a tie keeps seed s); the first stages are best-of-4's choices."]
    fig_seed_engines(seeds, recipe, folder)
    return [write_lines(folder / "results.md", lines), folder / "results.png"]


def _fresh_400(big: list[dict], column: str, key: str) -> list[str]:
    lines = ["", "On the 400 fresh terrains of `../heldout-400/` (terrain seed 40000, sampled, evaluation seed 0):", "",
             f"| seed | engine | {column} |", "| --- | --- | --- | --- |"]
    return lines + [f"| {b['seed']} | {b['engine']} | {b['successes_400']} / {b['episodes']} | "
                    f"{'not run' if b[key] is None else b[key]} |" for b in big]


def randomised_best_of_4(folder: Path) -> list[Path]:
    """`wide-staged-long-averaged-randomised-best-of-4`: best-of-4's second stage on randomised dynamics."""
    d = read_json(folder / "results.json")
    recipe, seeds, reproduced, big = d["recipe"], d["seeds"], d["first_stages_reproduced"], d["fresh_400"]
    lines = beside_table(f"# `{recipe}`: held-out successes per seed (100 terrains, seed 10000)",
                         "Each cell: this recipe (best-of-4, whose second stage ran the nominal dynamics).",
                         "first stage", seeds, lambda r: r["from"])
    lines += ["", "First stages trained again (validation, MuJoCo sampled, now / best-of-4's): "
              + ("; ".join(f"{k} {v['validation_now']} / {v['validation_best_of_4']}" for k, v in reproduced.items())
                 or "none") + "."]
    lines += fail_table(d["how_they_fail"], "randomised", "this recipe")
    if big:
        lines += _fresh_400(big, "this recipe | best-of-4", "best_of_4_successes_400")
    fig_seed_engines(seeds, recipe, folder)
    fig_beside_best_of_4(seeds, "randomised second stage", "The same first stages, second stage on nominal vs "
                         "randomised dynamics", folder / "vs_best_of_4.png")
    return [write_lines(folder / "results.md", lines), folder / "results.png", folder / "vs_best_of_4.png"]


def pybullet_finish(folder: Path) -> list[Path]:
    """Best-of-4's final policies, then a short finishing stage in PyBullet (a probe, not a recipe)."""
    d = read_json(folder / "results.json")
    probe, seeds, measured, big = d["probe"], d["seeds"], d["seeds_measured"], d["fresh_400"]
    lines = beside_table(f"# `{probe}`: held-out successes per seed (100 terrains, seed 10000)",
                         "Each cell: after the PyBullet finishing stage (its start, best-of-4's final policy of that "
                         "seed, before it).", "finishing stage", seeds,
                         lambda r: f"{r['training']['env_steps']:,} steps in {r['training']['engine']}, "
                                   f"{r['training']['wall_clock_s']:,} s")
    lines += ["", "The starts against ../ablation-wide-best-of-4's rows ("
              + ", ".join(label for _, label in SEED_ENGINE_COLUMNS) + "; start / documented): "
              + "; ".join(f"seed {r['seed']} " + " / ".join(str(r["best_of_4"][k]) for k in COLS) + "; "
                          + " / ".join(str(r["best_of_4_documented"][k]) for k in COLS) for r in seeds) + ".",
              "", "Training success (the last 100 finished episodes, in PyBullet) at the finishing stage's first and "
              "last update: " + "; ".join(f"seed {r['seed']} {r['training']['training_success_first']:.2f} -> "
                                          f"{r['training']['training_success_last']:.2f}" for r in seeds) + "."]
    lines += fail_table(d["how_they_fail"], "finish", "after the finishing stage")
    if big:
        lines += _fresh_400(big, "after the stage | its start", "start_successes_400")
    fig_seed_engines(seeds, f"{probe} (seeds {', '.join(map(str, measured))})", folder)
    fig_beside_best_of_4(seeds, "after a PyBullet finishing stage", "Best-of-4's final policies, before and after a "
                         "short finishing stage in PyBullet", folder / "vs_best_of_4.png",
                         base_label="the start (best-of-4)")
    return [write_lines(folder / "results.md", lines), folder / "results.png", folder / "vs_best_of_4.png"]
