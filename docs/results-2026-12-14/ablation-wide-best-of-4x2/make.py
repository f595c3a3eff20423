"""Builds results.json, results.md and results.png of this directory (python make.py EVAL_DIR) for
`wide-staged-long-averaged-best-of-4x2`: best-of-4's first-stage choices and seed-s second stages
(../ablation-wide-best-of-4/results.json), and session 26's `skatesim eval --json` outputs in EVAL_DIR:

- `v2_sS_ENGINE.json`: validation (100 terrains, terrain and evaluation seed 20000, sampled) of each
  second-stage candidate, S its training seed (`recipes.second_stage_seeds`: s and s + 1000), ENGINE
  mujoco, pybullet and warp. Seed s's candidate is best-of-4's own run (the same config from the same
  first stage: seeds 0 and 2 are its runs on disk, seed 1's was trained again from a retrained `wide_s1`);
- per seed whose s + 1000 candidate was kept: `held_RUN_mujoco`, `_mujoco_det`, `_pybullet` and `_warp`
  (held-out, as best_of_n.py lays out), with `heldout/index.json`.

A seed that keeps its own second stage keeps best-of-4's row."""
import json
import sys
from pathlib import Path

import numpy as np

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import SEEDS, seed_row  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import best_worst_engine, second_stage_runs  # noqa: E402
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines  # noqa: E402
from skatesim.train.experiments.recipes import read_recipe, second_stage_seeds  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

RECIPE = "wide-staged-long-averaged-best-of-4x2"
ENGINES = ("mujoco", "pybullet", "warp")
src = Path(sys.argv[1])
prev = json.loads((here.parent / "ablation-wide-best-of-4" / "results.json").read_text())
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
choices, seeds = [], []
for s, old in zip(SEEDS, prev["seeds"]):
    names = second_stage_runs(RECIPE, s)
    by_engine = {e: [json.loads((src / f"v2_s{c}_{e}.json").read_text())["successes"]
                     for c in second_stage_seeds(read_recipe(here / f"{RECIPE}.yaml"), s)] for e in ENGINES}
    fewest, chosen = best_worst_engine(names, by_engine)
    choices.append({"seed": s, "first_stage": old["from"], "candidates": names, "validation_successes": by_engine,
                    "fewest": fewest, "chosen": chosen})
    seeds.append({**old, "trained": f"best-of-4's: {old['trained']}"} if chosen == names[0]
                 else seed_row(src, chosen, s, old["from"], "session 26", amps, goal))
out = {"recipe": RECIPE, "validation": {**prev["validation"], "engines": list(ENGINES)},
       "first_stage_choices": prev["choices"], "second_stage_choices": choices, "seeds": seeds}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

cols = [c for c, _ in SEED_ENGINE_COLUMNS]
lines = [f"# `{RECIPE}`: held-out successes per seed (100 terrains, seed 10000)", "",
         "| seed | first stage | validation of s (MuJoCo / PyBullet / Warp) | of s + 1000 | kept | second stage | "
         "MuJoCo | deterministic | PyBullet | Warp (CPU) |", "| --- |" + " --- |" * 9]
for c, r in zip(choices, seeds):
    val = [" / ".join(str(c["validation_successes"][e][k]) for e in ENGINES) for k in range(len(c["candidates"]))]
    lines.append(f"| {r['seed']} | {c['first_stage']} | {' | '.join(val)} | {c['chosen']} | {r['trained']} | "
                 + " | ".join(str(r[k]) for k in cols) + " |")
lines.append("| mean | | | | | | " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f}" for k in cols) + " |")
lines += ["", "Each seed keeps the second stage whose fewest validation successes in the three engines are the "
          "most (a tie keeps seed s); the first stages are best-of-4's choices."]
(here / "results.md").write_text("\n".join(lines) + "\n")
fig_seed_engines(seeds, RECIPE, here)
