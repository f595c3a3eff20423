"""Builds a `wide-staged-long-averaged-best-of-N` directory's results.json, results.md and results.png
from the previous best-of-(N-1) directory's results.json and this session's `skatesim eval --json`
outputs (EVAL_DIR). Each best-of-N `make.py` calls :func:`make`.

EVAL_DIR holds `val_wide_sS.json` (validation, S the last of `recipes.candidate_seeds` for s = 0, 1, 2),
`heldout_wide_sS.json` (the same runs, held-out, MuJoCo sampled), `heldout/index.json` (the ablation's
held-out set) and, per seed whose new candidate won, `held_RUN_mujoco`, `_mujoco_det`, `_pybullet` and
`_warp`. A seed whose choice did not change keeps the previous directory's row: a run of a seed is
reproducible (session 20 retrained session 19's first stages to the same counts), and every best-of-n
second stage is the same config from the same start."""
import json
import math
from pathlib import Path

import numpy as np

from skatesim.terrain import load_terrain_set
from skatesim.train.experiments.ablation import AMPLITUDE_EDGES, best_candidate, run_name
from skatesim.train.report.evidence import failure_breakdown, off_terrain_note, successes_by_bin
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines
from skatesim.train.experiments.recipes import candidate_seeds, read_recipe
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config

SEEDS = (0, 1, 2)
BAR = 95  # the successes of 100 in every engine and seed


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate k / n (95 % for z = 1.96)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def rate_cell(cell: dict, amplitudes) -> dict:
    """A `skatesim eval --json` cell as a rate: its successes, episodes, Wilson 95 % interval and successes per
    amplitude quartile (``amplitudes``: its terrain set's, in order; the cell may cover the first few)."""
    k, n = cell["successes"], cell["episodes"]
    return {"successes": k, "episodes": n, "wilson95": wilson(k, n),
            "by_amplitude_quartile": successes_by_bin(cell["per_episode"], amplitudes[:n], AMPLITUDE_EDGES)}


def chance_of_bar(p: float, n: int = 100, bar: int = BAR) -> float:
    """P(at least ``bar`` successes of ``n``) for a policy whose success rate is ``p``."""
    return sum(math.comb(n, k) * p ** k * (1 - p) ** (n - k) for k in range(bar, n + 1))


def seed_row(src: Path, run: str, seed: int, first_stage: str, trained: str, amps, goal) -> dict:
    """A results row from ``run``'s held-out evaluations in ``src`` (``held_RUN_mujoco``, ``_mujoco_det``,
    ``_pybullet``, ``_warp``): the counts, and the MuJoCo sampled episodes' failures and quartiles."""
    count = lambda name: json.loads((src / f"held_{run}_{name}.json").read_text())  # noqa: E731
    m = count("mujoco")
    return {"seed": seed, "from": first_stage, "trained": trained, "mujoco": m["successes"],
            "deterministic": count("mujoco_det")["successes"], "pybullet": count("pybullet")["successes"],
            "warp": count("warp")["successes"], "failures": failure_breakdown(m["per_episode"], goal),
            "by_amplitude_quartile": [k for k, _ in successes_by_bin(m["per_episode"], amps, AMPLITUDE_EDGES)]}


def how_it_fails(episodes: list[dict], goal) -> dict:
    """One held-out cell's failures by how they ended, and the mean forward speed of its successes."""
    f = failure_breakdown(episodes, goal)
    return {"failures": f["failures"], "timed_out": f["timed_out"], "fell": f["fell"],
            "off_terrain": f["off_terrain"],
            "success_speed_mps": float(np.mean([e["forward_speed_mps"] for e in episodes if e["success"]]))}


def beside_table(title: str, note: str, column: str, seeds: list[dict], cell) -> list[str]:
    """results.md's first lines: per seed, ``cell(row)`` under ``column``, then each ``SEED_ENGINE_COLUMNS``
    count with best-of-4's (the row's ``best_of_4``) in brackets, and a mean row."""
    cols = [c for c, _ in SEED_ENGINE_COLUMNS]
    lines = [title, "", note, "", f"| seed | {column} | " + " | ".join(label for _, label in SEED_ENGINE_COLUMNS) + " |",
             "| --- | --- |" + " --- |" * len(cols)]
    lines += [f"| {r['seed']} | {cell(r)} | " + " | ".join(f"{r[k]} ({r['best_of_4'][k]})" for k in cols) + " |"
              for r in seeds]
    lines.append("| mean | | " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f} "
                                            f"({np.mean([r['best_of_4'][k] for r in seeds]):.1f})" for k in cols) + " |")
    return lines


def fail_table(fails: list[dict], key: str, what: str) -> list[str]:
    """results.md lines: per cell (``fails``' rows: seed, engine, ``key`` and ``best_of_4``, each a
    :func:`how_it_fails`), how the sampled held-out episodes fail, beside best-of-4's, and a totals row."""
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
                         base_label: str = "best-of-4 (nominal second stage)") -> None:
    """Each seed's held-out cells (``SEED_ENGINE_COLUMNS``) beside best-of-4's (its row's ``best_of_4``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = [c for c, _ in SEED_ENGINE_COLUMNS]
    fig, ax = plt.subplots(figsize=(8, 3.8))
    labels = [f"seed {r['seed']}\n{name.split(' (')[0]}{' det.' if k == 'deterministic' else ''}"
              for r in seeds for k, name in SEED_ENGINE_COLUMNS]
    x = np.arange(len(labels))
    ax.bar(x - 0.2, [r["best_of_4"][k] for r in seeds for k in cols], 0.4, label=base_label)
    ax.bar(x + 0.2, [r[k] for r in seeds for k in cols], 0.4, label=label)
    ax.axhline(95, color="k", ls="--", lw=1, label="issue's bar (95)")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylim(70, 101)
    ax.set_ylabel("successes / 100 held-out terrains")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def make(here: Path, prev_dir: Path, src: Path, n: int, session: str, prev_session: str | None = None) -> dict:
    """Writes here/results.{json,md,png}; ``prev_session`` names the session a previous row says was
    "this session" (best-of-2's rows were written that way)."""
    recipe = f"wide-staged-long-averaged-best-of-{n}"
    count = lambda name: json.loads((src / f"{name}.json").read_text())  # noqa: E731
    prev = json.loads((prev_dir / "results.json").read_text())
    rec = read_recipe(here / f"{recipe}.yaml")  # the recipe file beside its results
    cand_seeds = {s: candidate_seeds(rec, s) for s in SEEDS}
    candidates = {s: [run_name(rec.start_from, c) for c in cand_seeds[s]] for s in SEEDS}
    new = [candidates[s][-1] for s in SEEDS]  # the previous directory has every candidate but the last
    val = {**prev["validation"]["successes"], **{x: count(f"val_{x}")["successes"] for x in new}}
    heldout_first = {x: count(f"heldout_{x}")["successes"] for x in new}
    amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
    goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
    choices, seeds = [], []
    for s, old in zip(SEEDS, prev["seeds"]):
        names = candidates[s]
        chosen = best_candidate(names, [val[x] for x in names])
        choices.append({"seed": s, "candidates": names, "validation_successes": [val[x] for x in names],
                        "chosen": chosen})
        if chosen == old["from"]:  # the previous choice stands: its second stage is this recipe's
            where = old["trained"].replace("this session", prev_session) if prev_session else old["trained"]
            seeds.append({**old, "trained": where if where.startswith("best-of") else f"best-of-{n - 1}'s: {where}"})
            continue
        seeds.append(seed_row(src, run_name(recipe, s), s, chosen, session, amps, goal))
    out = {"recipe": recipe, "validation": {**prev["validation"], "successes": val}, "choices": choices,
           "new_first_stages_heldout": heldout_first, "seeds": seeds}
    (here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

    cols = [c for c, _ in SEED_ENGINE_COLUMNS]
    cands = " / ".join(["s"] + [f"s + {c}" for c in cand_seeds[0][1:]])
    lines = [f"# `{recipe}`: held-out successes per seed (100 terrains, seed 10000)", "",
             f"| seed | validation ({cands}) | continued | second stage | MuJoCo | deterministic | PyBullet | "
             "Warp (CPU) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c, r in zip(choices, seeds):
        lines.append(f"| {r['seed']} | {' / '.join(map(str, c['validation_successes']))} | {c['chosen']} | "
                     f"{r['trained']} | " + " | ".join(str(r[k]) for k in cols) + " |")
    lines.append("| mean | | | | " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f}" for k in cols) + " |")
    lines += ["", f"The three new `wide` first stages (seeds {', '.join(str(cand_seeds[s][-1]) for s in SEEDS)}) give "
              + " / ".join(map(str, heldout_first.values())) + " on the held-out terrains (MuJoCo, sampled) and "
              + " / ".join(str(val[x]) for x in heldout_first) + " on validation."]
    (here / "results.md").write_text("\n".join(lines) + "\n")
    fig_seed_engines(seeds, recipe, here)
    return out
