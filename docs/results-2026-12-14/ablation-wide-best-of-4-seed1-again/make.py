"""Builds results.json, results.md, first_stages.png and vs_best_of_4.png of this directory
(python make.py EVAL_DIR RUNS_DIR) for session 30's check: `wide-staged-long-averaged-best-of-4`'s whole
recipe for training seed 1, run again on another machine. Session 29 found that `wide_s1`, trained there
with the same code, packages, config and seed, gives another policy (44 on validation, against 97 four
times before); so does the recipe, choosing among its four first stages on that machine, still miss the
bar on seed 1?

RUNS_DIR holds `runs/wide_sS` for each candidate seed S of best-of-4's seed 1 (their `progress.csv` and
`environment.json` are read) and `runs/RECIPE_s1`, the second stage from this machine's choice (its
`progress.csv`: wall-clock and training success). EVAL_DIR holds
`heldout/index.json` and the `skatesim eval --json` outputs:

- `val_wide_sS_mujoco`: each candidate on the 100 validation terrains (terrain seed 20000, evaluation
  seed 20000, MuJoCo sampled: the recipe's own choice, `train/experiments/ablation.py`), and optionally
  `held_wide_sS_ENGINE`, the same on the held-out terrains (evaluation seed 0) in any of the engines
  (`mujoco_det`: MuJoCo deterministic);
- `held_again_s1_mujoco`, `_mujoco_det`, `_pybullet` and `_warp`: the recipe's second stage from that choice
  on the held-out terrains (terrain seed 10000, evaluation seed 0);
- `held_best-of-4_s1_*`: session 29's second stage from `wide_s1` on this machine (the start of
  ../ablation-pybullet-finish), when `wide_s1` is not the choice;
- optionally `val_again_s1_mujoco` and `val_again_s1_last_mujoco`: the second stage's final (averaged) policy
  and its last checkpoint on the validation terrains."""
import csv
import json
import sys
from pathlib import Path

import numpy as np

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import fig_beside_best_of_4, how_it_fails, seed_row  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import best_candidate, run_name  # noqa: E402
from skatesim.train.report.evidence import failure_breakdown, off_terrain_note  # noqa: E402
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS  # noqa: E402
from skatesim.train.experiments.recipes import candidate_seeds, read_recipe  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

RECIPE, SEED = "wide-staged-long-averaged-best-of-4", 1
ENGINES = ("mujoco", "pybullet", "warp")
if len(sys.argv) != 3 or not all(Path(a).is_dir() for a in sys.argv[1:]):
    sys.exit(f"usage: python make.py EVAL_DIR RUNS_DIR (got {sys.argv[1:]}: both must be directories)")
src, runs = Path(sys.argv[1]), Path(sys.argv[2]) / "runs"
load = lambda name: json.loads((src / f"{name}.json").read_text())  # noqa: E731
documented = json.loads((here.parent / "ablation-wide-best-of-4" / "results.json").read_text())
# the first stages' held-out counts (MuJoCo, sampled) where earlier directories recorded them
doc_held = {}
for d, key in (("ablation-wide-best-of-2", "first_stages_heldout_reproduced"),
               ("ablation-wide-best-of-3", "new_first_stages_heldout"), ("ablation-wide-best-of-4", "new_first_stages_heldout")):
    doc_held.update(json.loads((here.parent / d / "results.json").read_text())[key])
doc_row = documented["seeds"][SEED]
rec = read_recipe(here / f"{RECIPE}.yaml")  # the recipe file beside its results
names = [run_name(rec.start_from, c) for c in candidate_seeds(rec, SEED)]
needed = [src / f"{n}.json" for n in [f"val_{x}_mujoco" for x in names]
          + [f"held_again_s1_{e}" for e in (*ENGINES, "mujoco_det")]]
needed += [src / "heldout" / "index.json"] + [runs / x / "progress.csv" for x in (*names, run_name(RECIPE, SEED))]
if missing := [str(f) for f in needed if not f.is_file()]:
    sys.exit("make.py: missing " + ", ".join(missing))
val = {x: load(f"val_{x}_mujoco")["successes"] for x in names}
held_first = {x: {e: load(f"held_{x}_{e}")["successes"] for e in (*ENGINES, "mujoco_det")
                  if (src / f"held_{x}_{e}.json").is_file()} for x in names}
chosen = best_candidate(names, [val[x] for x in names])
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
cols = [c for c, _ in SEED_ENGINE_COLUMNS]


def first_stage(x: str) -> dict:
    """A candidate's training: wall-clock, last training success and the machine it ran on."""
    rows = list(csv.DictReader((runs / x / "progress.csv").open()))
    env = json.loads((runs / x / "environment.json").read_text())[-1]
    return {"env_steps": int(rows[-1]["env_steps"]), "wall_clock_s": round(float(rows[-1]["wall_clock_s"])),
            "training_success_last": float(rows[-1]["success_rate"]),
            "cpu": f"{env['cpu']}, {env.get('cpu_identity', 'identity not recorded')}"}


again = seed_row(src, "again_s1", SEED, chosen, "session 30", amps, goal)
rows = [{"policy": "documented (ablation-wide-best-of-4)", **{k: doc_row[k] for k in ("from", *cols)},
         "validation_of_start": documented["validation"]["successes"][doc_row["from"]]},
        {"policy": "this machine, the recipe's choice", **{k: again[k] for k in ("from", *cols)},
         "validation_of_start": val[chosen]}]
if chosen != "wide_s1":  # session 29's second stage from the documented choice, on this machine
    s29 = seed_row(src, "best-of-4_s1", SEED, "wide_s1", "session 29", amps, goal)
    rows.insert(1, {"policy": "this machine, from wide_s1 (not the recipe's choice here)",
                    **{k: s29[k] for k in ("from", *cols)}, "validation_of_start": val["wide_s1"]})
stage2 = [r for r in csv.DictReader((runs / run_name(RECIPE, SEED) / "progress.csv").open())]
ok2 = [float(r["success_rate"]) for r in stage2 if r["success_rate"] not in ("", "nan")]
second_training = {"env_steps": int(stage2[-1]["env_steps"]), "wall_clock_s": round(float(stage2[-1]["wall_clock_s"])),
                   "training_success_min": min(ok2), "training_success_max": max(ok2)}
fails = []
for e in ENGINES:
    episodes = load(f"held_again_s1_{e}")["per_episode"]
    where = failure_breakdown(episodes, goal)  # where the failures stopped, beside how they ended
    fails.append({"engine": e, **how_it_fails(episodes, goal), **{k: where[k] for k in ("past", "short", "beside",
                                                                                          "near_miss")}})
second_val = {k: load(f"val_{n}_mujoco")["successes"] for k, n in (("final", "again_s1"), ("last", "again_s1_last"))
              if (src / f"val_{n}_mujoco.json").is_file()}
out = {"recipe": RECIPE, "seed": SEED, "candidates": names, "chosen": chosen,
       "validation": {"this_machine": val, "documented": {x: documented["validation"]["successes"][x] for x in names}},
       "first_stages_heldout": {"this_machine": held_first, "documented": {x: doc_held[x] for x in names if x in doc_held}},
       "first_stages": {x: first_stage(x) for x in names}, "policies": rows, "how_it_fails": fails,
       "by_amplitude_quartile": again["by_amplitude_quartile"], "failures": again["failures"],
       "second_stage_validation": second_val,
       "second_stage_training": second_training}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

cpu = out["first_stages"][chosen]["cpu"]  # wide_s1 ran before runs recorded the identity
L = [f"# `{RECIPE}`, training seed 1, the whole recipe again on another machine", "",
     f"This machine: {cpu}. The documented runs' machines recorded only \"AMD EPYC\".", "",
     "The four first-stage candidates on the 100 validation terrains (MuJoCo, sampled):", "",
     "| candidate | validation, documented | validation, this machine | held-out, documented (MuJoCo) | held-out, this "
     "machine | training success here (last 100 episodes) | wall-clock here |", "| --- | --- | --- | --- | --- | --- | --- |"]
L += [f"| {x}{' (chosen here)' if x == chosen else ''} | {out['validation']['documented'][x]} | {val[x]} | "
      f"{doc_held.get(x, 'not recorded')} | {', '.join(f'{e} {k}' for e, k in held_first[x].items()) or 'not run'} | "
      f"{out['first_stages'][x]['training_success_last']:.2f} | {out['first_stages'][x]['wall_clock_s']:,} s |"
      for x in names]
L += ["", f"The documented choice was {doc_row['from']} "
      f"({documented['validation']['successes'][doc_row['from']]} on validation). The wall-clocks here are "
      "of three candidates trained at once on two cores (wide_s1: session 29's, alone on a core)."]
L += ["", "Seed 1's final policies on the 100 held-out terrains (terrain seed 10000, evaluation seed 0):", "",
      "| policy | first stage (its validation) | " + " | ".join(label for _, label in SEED_ENGINE_COLUMNS) + " |",
      "| --- | --- |" + " --- |" * len(cols)]
L += [f"| {r['policy']} | {r['from']} ({r['validation_of_start']}) | " + " | ".join(str(r[k]) for k in cols) + " |"
      for r in rows]
L += ["", f"The second stage: {second_training['env_steps']:,} env steps in {second_training['wall_clock_s']:,} s; "
      f"its training success (the last 100 finished episodes) stayed between {second_training['training_success_min']:.2f}"
      f" and {second_training['training_success_max']:.2f}."]
L += ["", "How the recipe's choice here fails on the held-out terrains (sampled):", "",
      "| engine | failures | timed out | fell (off the terrain) | stopped past / short / beside | near misses | "
      "success speed (m/s) |", "| --- | --- | --- | --- | --- | --- | --- |"]
L += [f"| {f['engine']} | {f['failures']} | {f['timed_out']} | {f['fell']}{off_terrain_note(f)} | {f['past']} / "
      f"{f['short']} / {f['beside']} | {f['near_miss']} | {f['success_speed_mps']:.3f} |" for f in fails]
L += ["", "A near miss came within two success radii (0.4 m) of the goal but never inside its circle."]
L += ["", "Successes per held-out amplitude quartile (MuJoCo, sampled): "
      + " / ".join(map(str, again["by_amplitude_quartile"])) + "."]
if second_val:
    L += ["", "The second stage on the validation terrains (MuJoCo, sampled): "
          + "; ".join(f"{'its final policy (the averaged weights)' if k == 'final' else 'its last checkpoint'} {n}"
                      for k, n in second_val.items()) + f", against its first stage's {val[chosen]}."]
(here / "results.md").write_text("\n".join(L) + "\n")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(6, 3.4))
x = np.arange(len(names))
ax.bar(x - 0.2, [out["validation"]["documented"][n] for n in names], 0.4, label="documented runs")
ax.bar(x + 0.2, [val[n] for n in names], 0.4, label="this machine")
ax.set_xticks(x, names)
ax.set_ylim(0, 101)
ax.set_ylabel("successes / 100 validation terrains")
ax.set_title("best-of-4's seed-1 first stages, the same config and seed on two machines", fontsize=9)
ax.legend(fontsize=7, loc="upper center")
fig.tight_layout()
fig.savefig(here / "first_stages.png", dpi=120)
plt.close(fig)
fig_beside_best_of_4([{**again, "best_of_4": {k: doc_row[k] for k in cols}}], "the recipe again, on this machine",
                     "Best-of-4's seed 1: documented, and the whole recipe again on another machine",
                     here / "vs_best_of_4.png", base_label="documented")
