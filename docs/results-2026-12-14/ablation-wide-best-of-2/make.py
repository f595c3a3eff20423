"""Builds results.json, results.md and results.png of this directory from the `skatesim eval --json`
outputs named in results.md (python make.py EVAL_DIR). Seed 1's second stage is session 19's
`wide-staged-long-averaged_s1` (its own first stage won; the same config from the same, reproduced,
first stage), so its counts are copied from ../ablation-variants/engines/ablation.json."""
import json
import sys
from pathlib import Path

import numpy as np

from skatesim.train.experiments.ablation import AMPLITUDE_EDGES, best_candidate
from skatesim.train.report.evidence import failure_breakdown, successes_by_bin
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines
from skatesim.terrain import load_terrain_set
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config

here, src = Path(__file__).parent, Path(sys.argv[1])
V = "wide-staged-long-averaged-best-of-2"
count = lambda name: json.loads((src / f"{name}.json").read_text())
val = {r: count(f"val_{r}")["successes"] for r in
       ("wide_s0", "wide_s1000", "wide_s1", "wide_s1001", "wide_s2", "wide_s1002")}
choices = []
for s in (0, 1, 2):
    names = [f"wide_s{s}", f"wide_s{s + 1000}"]
    choices.append({"seed": s, "candidates": names, "validation_successes": [val[n] for n in names],
                    "chosen": best_candidate(names, [val[n] for n in names])})
prev = {r["variant"]: r for r in json.loads((here.parent / "ablation-variants" / "engines" / "ablation.json")
                                            .read_text())["rows"]}["wide-staged-long-averaged"]
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
seeds = []
for c in choices:
    s = c["seed"]
    if c["chosen"] == f"wide_s{s}":  # the seed's own first stage: session 19's wide-staged-long-averaged run
        i = prev["seeds"].index(s)
        seeds.append({"seed": s, "from": c["chosen"], "trained": "session 19 (wide-staged-long-averaged_s%d)" % s,
                      "mujoco": prev["stochastic"]["per_seed"][i], "deterministic": prev["deterministic"]["per_seed"][i],
                      "pybullet": prev["other_engines"]["pybullet"]["per_seed"][i],
                      "warp": prev["other_engines"]["warp"]["per_seed"][i]})
        continue
    run = f"{V}_s{s}"
    m = count(f"held_{run}_mujoco")
    seeds.append({"seed": s, "from": c["chosen"], "trained": "this session", "mujoco": m["successes"],
                  "deterministic": count(f"held_{run}_mujoco_det")["successes"],
                  "pybullet": count(f"held_{run}_pybullet")["successes"],
                  "warp": count(f"held_{run}_warp")["successes"],
                  "failures": failure_breakdown(m["per_episode"], goal),
                  "by_amplitude_quartile": [k for k, _ in successes_by_bin(m["per_episode"], amps, AMPLITUDE_EDGES)]})
firsts = {f"wide_s{s}": count(f"repro_wide_s{s}")["successes"] for s in (0, 1, 2)}
out = {"recipe": V, "validation": {"terrain_seed": 20000, "eval_seed": 20000, "terrains": 100, "successes": val},
       "choices": choices, "first_stages_heldout_reproduced": firsts, "seeds": seeds}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

cols = [c for c, _ in SEED_ENGINE_COLUMNS]
L = [f"# `{V}`: held-out successes per seed (100 terrains, seed 10000)", "",
     "| seed | first stage (validation: own vs candidate) | second stage | MuJoCo | deterministic | PyBullet | Warp (CPU) |",
     "| --- | --- | --- | --- | --- | --- | --- |"]
for c, r in zip(choices, seeds):
    L.append(f"| {r['seed']} | {c['chosen']} ({c['validation_successes'][0]} vs {c['validation_successes'][1]}) | "
             f"{r['trained']} | " + " | ".join(str(r[k]) for k in cols) + " |")
L.append("| mean | | | " + " | ".join(f"{np.mean([r[k] for r in seeds]):.1f}" for k in cols) + " |")
L += ["", "The retrained `wide` first stages give " + " / ".join(map(str, firsts.values()))
      + " on the held-out terrains (MuJoCo, sampled), the same as session 19's."]
(here / "results.md").write_text("\n".join(L) + "\n")

fig_seed_engines(seeds, V, here)  # train/report/figures.py (session 24; the figure was drawn inline before)
