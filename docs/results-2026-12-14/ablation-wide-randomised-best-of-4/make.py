"""Builds results.json, results.md, results.png and vs_best_of_4.png of this directory (python make.py EVAL_DIR) for
`wide-staged-long-averaged-randomised-best-of-4`: best-of-4's second stage on randomised mass, servo gains
and friction, continuing best-of-4's chosen first stages (../ablation-wide-best-of-4/results.json).
Session 28's `skatesim eval --json` outputs in EVAL_DIR:

- `held_RUN_mujoco`, `_mujoco_det`, `_pybullet` and `_warp` per seed (held-out, as ../best_of_n.py lays
  out), with `heldout/index.json`;
- `val_wide_sS_mujoco`: validation of the retrained first stages, which must repeat best-of-4's counts
  (the runs are reproducible; seed 1's `wide_s1` was retrained in session 27);
- `held_best-of-4_sS_ENGINE`: best-of-4's own runs on the same held-out terrains (sampled), for the
  how-they-fail table (seed 0's run trained again this session, seeds 1 and 2 session 27's evaluations);
- optionally `big_RUN_ENGINE`: the 400 fresh terrains of ../heldout-400 (terrain seed 40000)."""
import json
import sys
from pathlib import Path

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import SEEDS, beside_table, fail_table, fig_beside_best_of_4, how_it_fails, seed_row  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import run_name  # noqa: E402
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

RECIPE = "wide-staged-long-averaged-randomised-best-of-4"
ENGINES = ("mujoco", "pybullet", "warp")
if len(sys.argv) != 2 or not Path(sys.argv[1]).is_dir():
    sys.exit(f"usage: python make.py EVAL_DIR (got {sys.argv[1:]}: EVAL_DIR must be a directory of evaluations)")
src = Path(sys.argv[1])
load = lambda name: json.loads((src / f"{name}.json").read_text())  # noqa: E731
prev = json.loads((here.parent / "ablation-wide-best-of-4" / "results.json").read_text())
big_prev = {(r["policy"], r["engine"]): r for r in
            json.loads((here.parent / "heldout-400" / "results.json").read_text())["rows"]}
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
cols = [c for c, _ in SEED_ENGINE_COLUMNS]
seeds, reproduced, big = [], {}, []
for s, choice, old in zip(SEEDS, prev["choices"], prev["seeds"]):
    first = choice["chosen"]
    if (src / f"val_{first}_mujoco.json").is_file():
        reproduced[first] = {"validation_now": load(f"val_{first}_mujoco")["successes"],
                             "validation_best_of_4": prev["validation"]["successes"][first]}
    run = run_name(RECIPE, s)
    row = seed_row(src, run, s, first, "session 28", amps, goal)
    seeds.append({**row, "best_of_4": {k: old[k] for k in cols}})
    for e in ENGINES:
        if (src / f"big_{run}_{e}.json").is_file():
            n = load(f"big_{run}_{e}")
            was = big_prev.get((f"seed{s}", e))
            big.append({"seed": s, "engine": e, "successes_400": n["successes"], "episodes": n["episodes"],
                        "best_of_4_successes_400": was["successes_400"] if was else None})


fails = [{"seed": s, "engine": e, "randomised": how_it_fails(load(f"held_{run_name(RECIPE, s)}_{e}")["per_episode"], goal),
          "best_of_4": how_it_fails(load(f"held_best-of-4_s{s}_{e}")["per_episode"], goal)} for s in SEEDS for e in ENGINES]
out = {"recipe": RECIPE, "first_stage_choices": prev["choices"], "first_stages_reproduced": reproduced,
       "seeds": seeds, "how_they_fail": fails, "fresh_400": big}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

lines = beside_table(f"# `{RECIPE}`: held-out successes per seed (100 terrains, seed 10000)",
                     "Each cell: this recipe (best-of-4, whose second stage ran the nominal dynamics).", "first stage",
                     seeds, lambda r: r["from"])
lines += ["", "First stages trained again (validation, MuJoCo sampled, now / best-of-4's): "
          + ("; ".join(f"{k} {v['validation_now']} / {v['validation_best_of_4']}" for k, v in reproduced.items())
             or "none") + "."]
lines += fail_table(fails, "randomised", "this recipe")
if big:
    lines += ["", "On the 400 fresh terrains of `../heldout-400/` (terrain seed 40000, sampled, evaluation seed 0):", "",
              "| seed | engine | this recipe | best-of-4 |", "| --- | --- | --- | --- |"]
    lines += [f"| {b['seed']} | {b['engine']} | {b['successes_400']} / {b['episodes']} | "
              f"{'not run' if b['best_of_4_successes_400'] is None else b['best_of_4_successes_400']} |" for b in big]
(here / "results.md").write_text("\n".join(lines) + "\n")
fig_seed_engines(seeds, RECIPE, here)

# beside best-of-4 from the same first stages: what the randomised second stage changed, cell by cell
fig_beside_best_of_4(seeds, "randomised second stage", "The same first stages, second stage on nominal vs randomised "
                     "dynamics", here / "vs_best_of_4.png")
