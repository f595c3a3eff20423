"""Builds results.json, results.md, results.png and vs_best_of_4.png of this directory
(python make.py EVAL_DIR RUNS_DIR) for session 29's probe: best-of-4's final policy, then a short finishing
stage in PyBullet (../finish_stage.py: best-of-4's second-stage config, trained in PyBullet, averaged over its
second half). RUNS_DIR holds the finishing runs (`RUN/progress.csv`, `RUN/config.yaml`); EVAL_DIR holds
`heldout/index.json` and the `skatesim eval --json` outputs:

- `held_RUN_mujoco`, `_mujoco_det`, `_pybullet` and `_warp` per finishing run (held-out, as ../best_of_n.py lays
  out); the seeds with these files are the seeds measured;
- `held_best-of-4_sS_mujoco`, `_mujoco_det`, `_pybullet` and `_warp`: the finishing stage's start on the same
  terrains, best-of-4's final policy of that seed as trained for this probe (seed 2: the shipped policy; seed 1:
  trained again, and not the run of ../ablation-wide-best-of-4, whose counts each row also gives);
- optionally `big_RUN_ENGINE` and `big_best-of-4_sS_ENGINE`: the 400 fresh terrains of ../heldout-400
  (terrain seed 40000), after the stage and its start (seed 2's start: ../heldout-400's rows of the shipped policy)."""
import csv
import json
import sys
from pathlib import Path

import yaml

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import SEEDS, beside_table, fail_table, fig_beside_best_of_4, how_it_fails, seed_row  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import run_name  # noqa: E402
from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

BASE = "wide-staged-long-averaged-best-of-4"
PROBE = f"{BASE}-pybullet-finish"
ENGINES = ("mujoco", "pybullet", "warp")
if len(sys.argv) != 3 or not all(Path(a).is_dir() for a in sys.argv[1:]):
    sys.exit(f"usage: python make.py EVAL_DIR RUNS_DIR (got {sys.argv[1:]}: both must be directories)")
src, runs = Path(sys.argv[1]), Path(sys.argv[2])
load = lambda name: json.loads((src / f"{name}.json").read_text())  # noqa: E731
prev = {r["seed"]: r for r in json.loads((here.parent / "ablation-wide-best-of-4" / "results.json").read_text())["seeds"]}
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
cols = [c for c, _ in SEED_ENGINE_COLUMNS]
measured = [s for s in SEEDS if (src / f"held_{run_name(PROBE, s)}_mujoco.json").is_file()]
if not measured:
    sys.exit(f"make.py: no held_{run_name(PROBE, 0)}_mujoco.json (or another seed's) in {src}")


def training(run: Path) -> dict:
    """The finishing stage's size, wall-clock and training success (the last 100 finished episodes)."""
    rows = list(csv.DictReader((run / "progress.csv").open()))
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    ok = [float(r["success_rate"]) for r in rows if r["success_rate"] not in ("", "nan")]
    return {"engine": cfg["env"]["backend"], "env_steps": int(rows[-1]["env_steps"]), "iterations": len(rows),
            "wall_clock_s": round(float(rows[-1]["wall_clock_s"])), "pybullet_workers": cfg["env"]["num_workers"],
            "training_success_first": ok[0], "training_success_last": ok[-1]}


seeds, fails = [], []
for s in measured:
    run = run_name(PROBE, s)
    row = seed_row(src, run, s, f"best-of-4's seed {s}", "session 29", amps, goal)
    base = {e: load(f"held_best-of-4_s{s}_{e}") for e in ENGINES}
    start = seed_row(src, f"best-of-4_s{s}", s, "", "", amps, goal)
    seeds.append({**row, "best_of_4": {k: start[k] for k in cols},  # the start: what the stage changed
                  "best_of_4_documented": {k: prev[s][k] for k in cols}, "training": training(runs / run)})
    fails += [{"seed": s, "engine": e, "finish": how_it_fails(load(f"held_{run}_{e}")["per_episode"], goal),
               "best_of_4": how_it_fails(base[e]["per_episode"], goal)} for e in ENGINES]
# seed 2's start is the shipped policy, whose 400-terrain cells are ../heldout-400's "seed2" rows
shipped_400 = {(2, r["engine"]): r["successes_400"] for r in
               json.loads((here.parent / "heldout-400" / "results.json").read_text())["rows"] if r["policy"] == "seed2"}


def start_400(s: int, e: str) -> int | None:
    if (src / f"big_best-of-4_s{s}_{e}.json").is_file():
        return load(f"big_best-of-4_s{s}_{e}")["successes"]
    return shipped_400.get((s, e))


big = [{"seed": s, "engine": e, "episodes": load(f"big_{run_name(PROBE, s)}_{e}")["episodes"],
        "successes_400": load(f"big_{run_name(PROBE, s)}_{e}")["successes"], "start_successes_400": start_400(s, e)}
       for s in measured for e in ENGINES if (src / f"big_{run_name(PROBE, s)}_{e}.json").is_file()]
out = {"probe": PROBE, "base": BASE, "seeds_measured": measured, "seeds": seeds, "how_they_fail": fails, "fresh_400": big}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

lines = beside_table(f"# `{PROBE}`: held-out successes per seed (100 terrains, seed 10000)",
                     "Each cell: after the PyBullet finishing stage (its start, best-of-4's final policy of that seed, "
                     "before it).", "finishing stage", seeds,
                     lambda r: f"{r['training']['env_steps']:,} steps in {r['training']['engine']}, "
                               f"{r['training']['wall_clock_s']:,} s")
lines += ["", "The starts against ../ablation-wide-best-of-4's rows (" + ", ".join(label for _, label in SEED_ENGINE_COLUMNS)
          + "; start / documented): "
          + "; ".join(f"seed {r['seed']} " + " / ".join(str(r["best_of_4"][k]) for k in cols) + "; "
                      + " / ".join(str(r["best_of_4_documented"][k]) for k in cols) for r in seeds) + ".",
          "", "Training success (the last 100 finished episodes, in PyBullet) at the finishing stage's first and last "
          "update: " + "; ".join(f"seed {r['seed']} {r['training']['training_success_first']:.2f} -> "
                                 f"{r['training']['training_success_last']:.2f}" for r in seeds) + "."]
lines += fail_table(fails, "finish", "after the finishing stage")
if big:
    lines += ["", "On the 400 fresh terrains of `../heldout-400/` (terrain seed 40000, sampled, evaluation seed 0):", "",
              "| seed | engine | after the stage | its start |", "| --- | --- | --- | --- |"]
    lines += [f"| {b['seed']} | {b['engine']} | {b['successes_400']} / {b['episodes']} | "
              f"{'not run' if b['start_successes_400'] is None else b['start_successes_400']} |"
              for b in big]
(here / "results.md").write_text("\n".join(lines) + "\n")
fig_seed_engines(seeds, f"{PROBE} (seeds {', '.join(map(str, measured))})", here)
fig_beside_best_of_4(seeds, "after a PyBullet finishing stage", "Best-of-4's final policies, before and after a "
                     "short finishing stage in PyBullet", here / "vs_best_of_4.png", base_label="the start (best-of-4)")
