"""Builds results.json, results.md and results.png of this directory (python make.py EVAL_DIR RUNS_DIR) for
session 31's check: on the machine where best-of-4's seed 1 chose `wide_s3001` and its second stage lost
(../ablation-wide-best-of-4-seed1-again), would best-of-4x2's rule (a second second stage, training seed
1001, the one kept whose worst engine on validation is best) have saved it, and would a rule that also
lets the first stage stand?

EVAL_DIR holds `heldout/index.json` and `skatesim eval --json` outputs, ENGINE each of mujoco, pybullet and
warp (`mujoco_det`: MuJoCo deterministic):

- `val_NAME_ENGINE` for NAME = `wide_s3001` (the chosen first stage), `again_s1` (its best-of-4 second
  stage, which is also best-of-4x2's seed-s candidate: the same config from the same start) and
  `alt_s1001` (best-of-4x2's seed-s + 1000 candidate): the 100 validation terrains (terrain and
  evaluation seed 20000, sampled), the cells `choose_second_stages` evaluates;
- `held_NAME_ENGINE` and `held_NAME_mujoco_det` for whichever of them were run on the held-out terrains
  (terrain seed 10000, evaluation seed 0);
- optionally `big_wide_s3001_ENGINE`: the first stage on the 400 fresh terrains of ../heldout-400
  (terrain seed 40000, evaluation seed 0), with those terrains' `big/index.json`.

RUNS_DIR holds `runs/wide-staged-long-averaged-best-of-4x2_s1001` (its `progress.csv`: wall-clock and
training success)."""
import csv
import json
import sys
from pathlib import Path

import numpy as np

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import rate_cell  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import AMPLITUDE_EDGES, best_worst_engine, run_name  # noqa: E402
from skatesim.train.report.evidence import failure_breakdown, successes_by_bin  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

ENGINES = ("mujoco", "pybullet", "warp")
RECIPE, SEED = "wide-staged-long-averaged-best-of-4x2", 1
FIRST, OWN, ALT = "wide_s3001", "again_s1", "alt_s1001"
LABEL = {FIRST: "first stage `wide_s3001`", OWN: "second stage, training seed 1 (best-of-4's)",
         ALT: "second stage, training seed 1001"}
if len(sys.argv) != 3 or not all(Path(a).is_dir() for a in sys.argv[1:]):
    sys.exit(f"usage: python make.py EVAL_DIR RUNS_DIR (got {sys.argv[1:]}: both must be directories)")
src, run = Path(sys.argv[1]), Path(sys.argv[2]) / "runs" / run_name(RECIPE, SEED + 1000)
needed = [src / f"val_{n}_{e}.json" for n in (FIRST, OWN, ALT) for e in ENGINES] + [run / "progress.csv",
                                                                                   src / "heldout" / "index.json"]
if missing := [str(f) for f in needed if not f.is_file()]:
    sys.exit("make.py: missing " + ", ".join(missing))
load = lambda name: json.loads((src / f"{name}.json").read_text())  # noqa: E731
count = lambda name: load(name)["successes"]  # noqa: E731
have = lambda name: (src / f"{name}.json").is_file()  # noqa: E731

val = {n: {e: count(f"val_{n}_{e}") for e in ENGINES} for n in (FIRST, OWN, ALT)}
held = {n: {e: count(f"held_{n}_{e}") for e in (*ENGINES, "mujoco_det") if have(f"held_{n}_{e}")}
        for n in (FIRST, OWN, ALT)}
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
held_amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
quartiles = {n: successes_by_bin(load(f"held_{n}_mujoco")["per_episode"], held_amps, AMPLITUDE_EDGES)
             for n in (FIRST, OWN, ALT) if have(f"held_{n}_mujoco")}
big = {e: load(f"big_{FIRST}_{e}") for e in ENGINES if have(f"big_{FIRST}_{e}")}
if big:  # how the first stage fails on them: where it stopped, and by terrain amplitude
    amps = [t.amplitude for t in load_terrain_set(src / "big" / "index.json")]
    big = {e: {**rate_cell(d, amps), **failure_breakdown(d["per_episode"], goal)} for e, d in big.items()}
by_engine = lambda names: {e: [val[n][e] for n in names] for e in ENGINES}  # noqa: E731
fewest, kept_4x2 = best_worst_engine([OWN, ALT], by_engine([OWN, ALT]))
# the first stage last, so a tie keeps a second stage: the first stands only where it is strictly better
_, kept_guard = best_worst_engine([OWN, ALT, FIRST], by_engine([OWN, ALT, FIRST]))
rows = list(csv.DictReader((run / "progress.csv").open()))
ok = [float(r["success_rate"]) for r in rows if r["success_rate"] not in ("", "nan")]
out = {"seed": SEED, "first_stage": FIRST, "validation": val, "heldout": held,
       "heldout_by_amplitude_quartile_mujoco": quartiles, "heldout_400_first_stage": big,
       "kept": {"wide-staged-long-averaged-best-of-4": OWN, RECIPE: kept_4x2,
                "best worst engine of the first and both second stages (not a recipe)": kept_guard},
       "second_stage_fewest": dict(zip((OWN, ALT), fewest)),
       "alt_training": {"env_steps": int(rows[-1]["env_steps"]), "wall_clock_s": round(float(rows[-1]["wall_clock_s"])),
                        "training_success_min": min(ok), "training_success_max": max(ok)}}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

cell = lambda d, e: str(d[e]) if e in d else "not run"  # noqa: E731
L = ["# Best-of-4's seed 1 on another machine: the second-stage rules", "",
     "Validation (100 terrains, terrain and evaluation seed 20000, sampled) and held-out (100 terrains, seed "
     "10000, evaluation seed 0) successes; the first stage is the one best-of-4's validation chose here.", "",
     "| policy | validation MuJoCo | PyBullet | Warp (CPU) | worst | held-out MuJoCo | deterministic | PyBullet | "
     "Warp (CPU) |", "| --- |" + " --- |" * 8]
L += [f"| {LABEL[n]} | " + " | ".join(str(val[n][e]) for e in ENGINES) + f" | {min(val[n].values())} | "
      + " | ".join(cell(held[n], e) for e in ("mujoco", "mujoco_det", "pybullet", "warp")) + " |"
      for n in (FIRST, OWN, ALT)]
L += ["", "Held-out successes per amplitude quartile (MuJoCo, sampled; edges "
      + ", ".join(f"{a:g}" for a in AMPLITUDE_EDGES) + " m):", ""]
L += [f"- {LABEL[n]}: " + " / ".join(f"{k} of {m}" for k, m in q) for n, q in quartiles.items()]
L += ["", "What each rule keeps:", "",
      f"- best-of-4 (its one second stage): {LABEL[OWN]};",
      f"- best-of-4x2 (the second stage whose worst engine on validation is best, a tie keeping training seed 1): "
      f"{LABEL[kept_4x2]};",
      f"- the same over the first stage and both second stages, a tie keeping a second stage (not a recipe): "
      f"{LABEL[kept_guard]}."]
if big:
    L += ["", "The first stage on the 400 fresh terrains of ../heldout-400 (terrain seed 40000, evaluation seed 0, "
          "sampled):", "", "| engine | successes | rate (95 % interval) | failures: fell / timed out / other | stopped past / "
          "short / beside | near misses | successes per amplitude quartile |", "| --- |" + " --- |" * 6]
    L += [f"| {e} | {b['successes']} of {b['episodes']} | {100 * b['successes'] / b['episodes']:.1f} % "
          f"({100 * b['wilson95'][0]:.1f}-{100 * b['wilson95'][1]:.1f}) | {b['fell']} / {b['timed_out']} / "
          f"{b['failures'] - b['fell'] - b['timed_out']} | {b['past']} / "
          f"{b['short']} / {b['beside']} | {b['near_miss']} | "
          + " / ".join(f"{k} of {n}" for k, n in b["by_amplitude_quartile"]) + " |" for e, b in big.items()]
    L += ["", "A near miss came within two success radii (0.4 m) of the goal but never inside its circle. \"Other\": "
          "ended early without a fall, by the reset of a diverged simulation (the evaluation logs each one)."]
a = out["alt_training"]
L += ["", f"The seed-1001 second stage: {a['env_steps']:,} env steps in {a['wall_clock_s']:,} s (sharing the two "
      f"cores with evaluations); its training success (the last 100 finished episodes) stayed between "
      f"{a['training_success_min']:.2f} and {a['training_success_max']:.2f}."]
(here / "results.md").write_text("\n".join(L) + "\n")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, axes = plt.subplots(1, 2, figsize=(9, 4), sharey=True)
x = np.arange(len(ENGINES))
for ax, data, title in ((axes[0], val, "validation"), (axes[1], held, "held-out")):
    for k, n in enumerate((FIRST, OWN, ALT)):
        ax.bar(x + (k - 1) * 0.27, [data[n].get(e, 0) for e in ENGINES], 0.27, label=LABEL[n].replace("`", ""))
    ax.axhline(95, color="k", ls="--", lw=1, label="issue's bar (95)")
    ax.set_xticks(x, ENGINES)
    ax.set_title(f"{title} (a missing bar: not run)", fontsize=9)
if big:  # the first stage's rate on 400 fresh terrains, as successes per 100
    on = [k for k, e in enumerate(ENGINES) if e in big]
    rate = np.array([100 * big[ENGINES[k]]["successes"] / big[ENGINES[k]]["episodes"] for k in on])
    lo, hi = (np.array([100 * big[ENGINES[k]]["wilson95"][j] for k in on]) for j in (0, 1))
    axes[1].errorbar(x[on] - 0.27, rate, yerr=[rate - lo, hi - rate], fmt="kx", capsize=3,
                     label="first stage on 400 fresh terrains (per 100, 95 % interval)")
axes[0].set_ylim(70, 101)
axes[0].set_ylabel("successes / 100 terrains (sampled)")
handles = {l: h for ax in axes for h, l in zip(*ax.get_legend_handles_labels())}
fig.legend(handles.values(), handles.keys(), fontsize=7, loc="lower center", ncol=3)
fig.suptitle("Seed 1 on another machine: first stage, and its two second stages", fontsize=10)
fig.tight_layout(rect=(0, 0.1, 1, 1))
fig.savefig(here / "results.png", dpi=120)
plt.close(fig)
