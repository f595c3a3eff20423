"""The summary of every recipe measured for issue 18 (ablation-summary/), one row per recipe on one set of
first stages, every count read from the results folders beside it (their `ablation.json` and
`results.json`; nothing typed in by hand).

Each row is one recipe on one set of first stages, over its 3 training seeds, on the 100 held-out terrains
(terrain seed 10000, sampled unless said). The same recipe on another set of first stages is another row: a
set is one draw of the first stages, and a recipe's mean moved by up to 9 points from one draw to the next.
A control that an ablation folder lists again beside a new variant (the same recipe, seeds and counts) is
one row, with the engines of every listing."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from skatesim.backends.engines import REFERENCE_ENGINE
from skatesim.train.experiments.recipes import read_recipe
from skatesim.train.experiments.results_best_of import BAR
from skatesim.train.experiments.results_files import read_json, write_json, write_lines, write_png
from skatesim.train.runs.figures import pyplot

ENGINES = ("mujoco", "pybullet", "warp")
LABELS = {"mujoco": "MuJoCo", "pybullet": "PyBullet", "warp": "Warp (CPU)"}
# `skatesim ablation` directories in the order they were measured (a row's first listing names its source)
ABLATION_DIRS = ("ablation", "ablation-head", "ablation-continued", "ablation-entropy", "ablation-no-entropy",
                 "ablation-long", "ablation-anneal", "ablation-tight", "ablation-tight-0.15", "ablation-pybullet",
                 "ablation-staged-set3", "ablation-averaged", "ablation-slippery", "ablation-big-batch",
                 "ablation-long-averaged", "ablation-3m-averaged", "ablation-set4", "ablation-set4/staged-averaged",
                 "ablation-best-of-2/set3", "ablation-best-of-2/set4", "ablation-variants", "ablation-variants/engines",
                 "ablation-curriculum", "ablation-randomised", "ablation-no-obs-norm")
# best-of-n folders (their own generators below): per-seed cells, continuing `wide` first stages
BEST_OF_DIRS = ("ablation-wide-best-of-2", "ablation-wide-best-of-3", "ablation-wide-best-of-4",
                "ablation-wide-best-of-4x2", "ablation-wide-randomised-best-of-4")
# a set of `paper` first stages is named by its sampled held-out counts (seeds 0, 1, 2; set 4: seeds 3, 4, 5)
FIRST_STAGE_SETS = {(70, 49, 88): "set 1", (82, 55, 75): "set 2", (32, 88, 83): "set 3", (31, 68, 80): "set 4"}


def ablation_rows(results: Path) -> list[dict]:
    """Every `ablation.json` row, a control listed again merged into its first listing."""
    rows: dict[tuple, dict] = {}
    for rel in ABLATION_DIRS:
        d = read_json(results / rel / "ablation.json")
        trained_in = d["config"]["backends"][0]
        paper = next((r for r in d["rows"] if r["variant"] == "paper"), None)
        file_set = FIRST_STAGE_SETS.get(tuple(paper["stochastic"]["per_seed"])) if paper else None
        for r in d["rows"]:
            # a row trained in the reference engine (the ablation's default) needs no note
            recipe = (r["variant"] if trained_in == REFERENCE_ENGINE
                      else f"{r['variant']} (trained in {LABELS[trained_in]})")
            if r["variant"] == "paper":
                first = f"is {file_set}" if file_set else "none"
            elif r.get("starts_from") == "paper":
                first = file_set
            elif r.get("starts_from"):
                first = f"`{r['starts_from']}`, seeds {', '.join(map(str, r['seeds']))}"
            else:
                first = "none"
            cells = {trained_in: r["stochastic"]["per_seed"], "deterministic": r["deterministic"]["per_seed"],
                     **{e: c["per_seed"] for e, c in (r.get("other_engines") or {}).items()}}
            key = (recipe, tuple(r["seeds"]), tuple(cells[trained_in]), tuple(cells["deterministic"]))
            if key in rows:  # listed again: keep the first listing, add the engines it lacked
                rows[key]["successes"] = {**cells, **rows[key]["successes"]}
                continue
            f = r["failures"]
            rows[key] = {"recipe": recipe, "first_stages": first, "seeds": r["seeds"], "trained_in": trained_in,
                         "successes": cells, "failures_fell": f["fell"], "failures_timed_out": f["timed_out"],
                         "by_amplitude_quartile": [q["mean"] for q in r["by_amplitude_quartile"]],
                         "env_steps": int(r["train_steps"]["mean"]),
                         "wall_clock_s": r["train_wall_clock_s"]["mean"], "source": f"{rel}/"}
    return list(rows.values())


def best_of_rows(results: Path, stage_steps: tuple[int, int]) -> list[dict]:
    """The best-of-n directories' rows. Their cost is n first stages and m second stages of the recipe, at the
    env steps each stage took in `ablation-variants/` (``stage_steps``: `wide`'s and its second stage's)."""
    out = []
    for rel in BEST_OF_DIRS:
        d = read_json(results / rel / "results.json")
        rec = read_recipe(results / rel / f"{d['recipe']}.yaml")  # the recipe file beside its results
        seeds = d["seeds"]
        known = [r for r in seeds if "failures" in r]
        seconds = f", then the better of {rec.second_stage_candidates} second stages" * (rec.second_stage_candidates > 1)
        out.append({"recipe": d["recipe"], "first_stages": f"`wide`, the best of {rec.first_stage_candidates} per seed"
                    f" on validation{seconds}", "seeds": [r["seed"] for r in seeds], "trained_in": "mujoco",
                    "successes": {k: [r[k] for r in seeds] for k in ("mujoco", "deterministic", "pybullet", "warp")},
                    # a seed whose row is an earlier directory's run may not carry its failure kinds
                    "failures_fell": sum(r["failures"]["fell"] for r in known),
                    "failures_timed_out": sum(r["failures"]["timed_out"] for r in known),
                    "failure_kinds_of_seeds": [r["seed"] for r in known],
                    "by_amplitude_quartile": None,
                    "env_steps": rec.first_stage_candidates * stage_steps[0] + rec.second_stage_candidates * stage_steps[1],
                    "wall_clock_s": None, "source": f"{rel}/"})
    return out


def judged(row: dict) -> dict:
    """The row's means, its largest loss on a move to another engine, and its seeds at the bar in all three."""
    s = row["successes"]
    home = s[row["trained_in"]]
    others = [e for e in ENGINES if e != row["trained_in"] and e in s]
    losses = [h - c for e in others for h, c in zip(home, s[e])]
    complete = all(e in s for e in ENGINES)
    return {**row, "mean": {k: float(np.mean(v)) for k, v in s.items()},
            "failures": len(home) * 100 - sum(home),
            "largest_engine_loss": max(losses) if losses else None,
            "seeds_at_bar_in_every_engine": (sum(all(s[e][i] >= BAR for e in ENGINES) for i in range(len(home)))
                                             if complete else None),
            "worst_engine_per_seed": [min(s[e][i] for e in ENGINES if e in s) for i in range(len(home))]}


def seed1_again(results: Path) -> list[dict]:
    """Seed 1 of the best recipe trained again on another machine (sessions 29-32, an AMD EPYC family 25 model 17):
    its first stages, the second stage the recipe chose, and the diagnostic second stages from the same starts."""
    d = read_json(results / "ablation-wide-second-stage-2x2" / "results.json")
    return [{"label": v["label"], "validation": v["validation"], "heldout": v["heldout"]} for v in d.values()]


def seed1_table(rows: list[dict]) -> list[str]:
    lines = ["| policy (seed 1, trained again) | validation MuJoCo / PyBullet / Warp | held-out MuJoCo / deterministic "
             "/ PyBullet / Warp | held-out worst engine |", "| --- | --- | --- | --- |"]
    for r in rows:
        v, h = r["validation"], r["heldout"]
        val = " / ".join(str(v.get(e, "-")) for e in ENGINES)
        held = " / ".join(str(h.get(e, "-")) for e in ("mujoco", "mujoco_det", "pybullet", "warp"))
        measured = [e for e in ENGINES if e in h]
        worst = f"{min(h[e] for e in measured)}"
        if len(measured) < len(ENGINES):
            worst += f" (of {', '.join(LABELS[e] for e in measured)})"
        lines.append(f"| {r['label']} | {val} | {held} | {worst} |")
    return lines


def mean_cell(row: dict, engine: str) -> str:
    v = row["successes"].get(engine)
    if v is None:
        return "-"
    return f"{np.mean(v):.1f} ({' / '.join(map(str, v))})"


def table(rows: list[dict]) -> list[str]:
    lines = ["| recipe | first stages | MuJoCo sampled: mean (per seed) | deterministic | PyBullet | Warp (CPU) | "
             "largest engine loss | seeds >= 95 in all three | failures in the training engine (fell / timed out) "
             "| env steps per seed | wall-clock per seed (h) | source |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        loss = "n/a" if r["largest_engine_loss"] is None else f"{r['largest_engine_loss']:+d}"
        bar = "n/a" if r["seeds_at_bar_in_every_engine"] is None else f"{r['seeds_at_bar_in_every_engine']} of 3"
        kinds = f"{r['failures_fell']} / {r['failures_timed_out']}"
        if r.get("failure_kinds_of_seeds") is not None and len(r["failure_kinds_of_seeds"]) < len(r["seeds"]):
            kinds += f" (kinds of seeds {', '.join(map(str, r['failure_kinds_of_seeds']))} only)"
        wall = "not recorded" if r["wall_clock_s"] is None else f"{r['wall_clock_s'] / 3600:.2f}"
        lines.append(f"| `{r['recipe']}` | {r['first_stages']} | {mean_cell(r, 'mujoco')} | "
                     f"{np.mean(r['successes']['deterministic']):.1f} | {mean_cell(r, 'pybullet')} | {mean_cell(r, 'warp')} | "
                     f"{loss} | {bar} | {r['failures']}: {kinds} | {r['env_steps']:,} | {wall} | `{r['source']}` |")
    return lines


def figure(rows: list[dict], path: Path) -> Path:
    """Each row's seeds at their worst measured engine, beside the bar: the issue's criterion in one glance."""
    fig, ax = pyplot().subplots(figsize=(8, 0.28 * len(rows) + 1.6))
    y = np.arange(len(rows))[::-1]
    full = [r["seeds_at_bar_in_every_engine"] is not None for r in rows]
    for k, marker in enumerate("o^s"):
        xs = [r["worst_engine_per_seed"][k] for r in rows]
        ys = y + (1 - k) * 0.22  # seeds side by side: equal counts would hide each other
        ax.scatter([x for x, f in zip(xs, full) if f], [v for v, f in zip(ys, full) if f], marker=marker, s=20,
                   color=f"C{k}", label=f"seed {k} (set 4: seed {k + 3})")
        ax.scatter([x for x, f in zip(xs, full) if not f], [v for v, f in zip(ys, full) if not f], marker=marker,
                   s=20, facecolors="none", edgecolors=f"C{k}")
    ax.axvline(BAR, color="k", ls="--", lw=1, label=f"issue's bar ({BAR})")
    ax.set_yticks(y, [f"{r['recipe']} [{r['first_stages'].split(',')[0].replace('`', '')}]" for r in rows],
                  fontsize=6.5)
    ax.set_xlim(0, 101)
    ax.set_xlabel("successes / 100 held-out terrains in the seed's worst engine\n"
                  "(hollow: worst of MuJoCo and PyBullet, Warp not measured)", fontsize=8)
    ax.set_title("Every recipe measured (issue 18): each seed's worst engine", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(axis="x", lw=0.3)
    fig.tight_layout()
    return write_png(fig, path)


def best_line(best: dict, rows: list[dict]) -> str:
    full = sum((r["seeds_at_bar_in_every_engine"] or 0) == len(r["seeds"]) for r in rows)
    return (f"Best by the issue's criterion (seeds at >= {BAR} in every engine, then the worst seed's worst engine): "
            f"`{best['recipe']}`, {best['seeds_at_bar_in_every_engine']} of {len(best['seeds'])} seeds, its seeds' "
            f"worst engines {' / '.join(map(str, best['worst_engine_per_seed']))}. "
            + (f"{full} rows have every seed at the bar." if full else "No row has every seed at the bar."))


def summary_folder(folder: Path) -> list[Path]:
    """The generator of ``RESULTS/ablation-summary``: reads the folders beside it."""
    return summary(Path(folder).parent, folder)


def summary(results: Path, out: Path | None = None) -> list[Path]:
    """Writes summary.{json,md,png} of ``results``/ablation-summary (or of ``out``) from the folders it lists."""
    out = Path(out) if out is not None else Path(results) / "ablation-summary"
    measured = ablation_rows(results)
    wide = next(r for r in measured if r["recipe"] == "wide")
    second = next(r for r in measured if r["recipe"] == "wide-staged-long-averaged")
    rows = [judged(r) for r in measured + best_of_rows(results, (wide["env_steps"], second["env_steps"] - wide["env_steps"]))]
    again = seed1_again(results)
    write_json(out / "summary.json", {"recipes": rows, "best_of_4_seed_1_again": again})
    best = max((r for r in rows if r["seeds_at_bar_in_every_engine"] is not None),
               key=lambda r: (r["seeds_at_bar_in_every_engine"], min(r["worst_engine_per_seed"]),
                              np.mean(r["worst_engine_per_seed"])))
    lines = ["# Every recipe measured for issue 18, one row each", "",
             "Held-out successes of 100 terrains (seed 10000, amplitude [0, 0.2] m, mu [0.5, 1]), sampled unless "
             "said, over each recipe's 3 training seeds (0, 1, 2; set 4: 3, 4, 5), trained in MuJoCo unless said. "
             "A set is one draw of the `paper` first stages that a second stage continues (each set's `paper` row "
             "names it). The largest engine loss is the training engine's count minus another engine's, the "
             "largest over seeds and engines (negative: every other engine did better). Failures are counted in "
             "the training engine, sampled, over the seeds; their kinds come from the sampled episodes. A second "
             "stage's env steps and wall-clock include its first stage's (best-of-n: every candidate's). Made by "
             "`skatesim report docs/results-2026-12-14` from the directories in the source column (a row's first "
             "listing there, in the order of `ABLATION_DIRS` in `skatesim.train.experiments.results_summary`); figure: `summary.png`. A `-` is an engine with no evaluation in the row's JSON (NOTES.md has "
             "Warp by hand for set 3's `staged` and `staged-averaged`: 87.3 and 89.7).", "",
             *table(rows), "",
             best_line(best, rows), "",
             "## The best recipe's seed 1, trained again on another machine", "",
             "Every row above is one training per seed. On the machine of sessions 29-32 (an AMD EPYC, family 25 "
             "model 17, AVX-512) the same code, packages, config and seeds trained to other runs. There, best-of-4's "
             "validation chose `wide_s3001` for seed 1, and its second stage lost what that first stage had. The "
             "other second stages from the same starts are diagnostics, not recipes "
             "(`ablation-wide-second-stage-2x2/`, `ablation-wide-best-of-4-seed1-again/`). Validation: 100 "
             "terrains of seed 20000; `-`: not measured.", "", *seed1_table(again)]
    return [out / "summary.json", write_lines(out / "summary.md", lines), figure(rows, out / "summary.png")]
