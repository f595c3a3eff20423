"""Builds results.json, results.md and results.png of this directory (python make.py EVAL_DIR).

EVAL_DIR holds the `skatesim eval --json` outputs of this session: `val_wide_sS.json` (validation,
S = 2000, 2001, 2002), `heldout_wide_sS.json` (the same runs, held-out, MuJoCo sampled) and, per seed
whose s + 2000 candidate won, `held_RUN_mujoco`, `_mujoco_det`, `_pybullet`, `_warp`, and its
`heldout/index.json` (the ablation's held-out set). The first two candidates' validation counts and
the rows of seeds whose choice did not change come from ../ablation-wide-best-of-2/results.json:
a run of a seed is reproducible (session 20 retrained session 19's first stages to the same counts),
and best-of-3's second stage is best-of-2's config from the same start."""
import json
import sys
from pathlib import Path

import numpy as np

from skatesim.terrain import load_terrain_set
from skatesim.train.ablation import AMPLITUDE_EDGES, best_candidate
from skatesim.train.evidence import failure_breakdown, successes_by_bin
from skatesim.train.figures import SEED_ENGINE_COLUMNS, fig_seed_engines
from skatesim.train.reproduce import ReproduceConfig, goal_env_config

here, src = Path(__file__).parent, Path(sys.argv[1])
V = "wide-staged-long-averaged-best-of-3"
count = lambda name: json.loads((src / f"{name}.json").read_text())  # noqa: E731
prev = json.loads((here.parent / "ablation-wide-best-of-2" / "results.json").read_text())
val = {**prev["validation"]["successes"], **{f"wide_s{s}": count(f"val_wide_s{s}")["successes"]
                                             for s in (2000, 2001, 2002)}}
heldout_first = {f"wide_s{s}": count(f"heldout_wide_s{s}")["successes"] for s in (2000, 2001, 2002)}
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
choices, seeds = [], []
for s, old in zip((0, 1, 2), prev["seeds"]):
    names = [f"wide_s{s + k * 1000}" for k in range(3)]
    chosen = best_candidate(names, [val[n] for n in names])
    choices.append({"seed": s, "candidates": names, "validation_successes": [val[n] for n in names], "chosen": chosen})
    if chosen == old["from"]:  # best-of-2's choice stands: its second stage is this recipe's
        where = old["trained"].replace("this session", "session 20")  # best-of-2's results.md was session 20's
        seeds.append({**old, "trained": f"best-of-2's: {where}"})
        continue
    run = f"{V}_s{s}"
    m = count(f"held_{run}_mujoco")
    seeds.append({"seed": s, "from": chosen, "trained": "session 24", "mujoco": m["successes"],
                  "deterministic": count(f"held_{run}_mujoco_det")["successes"],
                  "pybullet": count(f"held_{run}_pybullet")["successes"],
                  "warp": count(f"held_{run}_warp")["successes"],
                  "failures": failure_breakdown(m["per_episode"], goal),
                  "by_amplitude_quartile": [k for k, _ in successes_by_bin(m["per_episode"], amps, AMPLITUDE_EDGES)]})
out = {"recipe": V, "validation": {**prev["validation"], "successes": val}, "choices": choices,
       "new_first_stages_heldout": heldout_first, "seeds": seeds}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

cols = [c for c, _ in SEED_ENGINE_COLUMNS]
L = [f"# `{V}`: held-out successes per seed (100 terrains, seed 10000)", "",
     "| seed | validation (s / s + 1000 / s + 2000) | continued | second stage | MuJoCo | deterministic | PyBullet | "
     "Warp (CPU) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
for c, r in zip(choices, seeds):
    L.append(f"| {r['seed']} | {' / '.join(map(str, c['validation_successes']))} | {c['chosen']} | {r['trained']} | "
             + " | ".join(str(r[k]) for k in cols) + " |")
L.append("| mean | | | | " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f}" for k in cols) + " |")
L += ["", "The three new `wide` first stages (seeds 2000, 2001, 2002) give "
      + " / ".join(map(str, heldout_first.values())) + " on the held-out terrains (MuJoCo, sampled) and "
      + " / ".join(str(val[n]) for n in heldout_first) + " on validation."]
(here / "results.md").write_text("\n".join(L) + "\n")

fig_seed_engines(seeds, V, here)
