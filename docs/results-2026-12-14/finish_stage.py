"""Trains a short finishing stage in another engine from a second stage's final policy (session 29's
probe, not a recipe): RECIPE's own config (`AblationConfig.train_config`: its PPO fields, env range,
averaging over the stage's second half) with ENGINE as the training engine, STEPS env steps and a
checkpoint every 5 updates (so the average holds more than a few), into OUT/runs/RECIPE-ENGINE-finish_sS:

    python finish_stage.py RECIPE OUT ENGINE STEPS SEED:SECOND_STAGE_RUN [SEED:SECOND_STAGE_RUN ...]

SECOND_STAGE_RUN is a run directory, a checkpoint or `pretrained:NAME` (a shipped policy, written to
OUT/init_sS.pt as the checkpoint a run would write, without optimiser state, which a stage's start
never reads). Session 29's runs are what `python finish_stage.py wide-staged-long-averaged-best-of-4 D
pybullet 250000 1:D/runs/wide-staged-long-averaged-best-of-4_s1
2:pretrained:goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3` builds (its own driver trained the same
configs in one process per seed, after seed 1's first two stages; seed 0 was not run)."""
import sys
from dataclasses import replace
from pathlib import Path

import torch

from skatesim import pretrained
from skatesim.train.experiments.ablation_plan import AblationConfig, run_name
from skatesim.train.jobs.units import JobRunner
from skatesim.train.runs.checkpoints import checkpoint_path
from skatesim.train.jobs.training import train_runs

USAGE = "usage: python finish_stage.py RECIPE OUT ENGINE STEPS SEED:SECOND_STAGE_RUN [SEED:SECOND_STAGE_RUN ...]"
ENGINES = ("mujoco", "pybullet", "warp")
if (len(sys.argv) < 6 or sys.argv[3] not in ENGINES or not sys.argv[4].isdigit() or int(sys.argv[4]) < 1
        or any(":" not in a or not a.split(":", 1)[0].isdigit() for a in sys.argv[5:])):
    sys.exit(f"{USAGE}\n(got {sys.argv[1:]}: ENGINE one of {', '.join(ENGINES)}, STEPS an integer >= 1, each run after "
             "them SEED:PATH, SEED a training seed)")
recipe, out, engine, steps = sys.argv[1], Path(sys.argv[2]), sys.argv[3], int(sys.argv[4])
# the training engine is the ablation's first backend
ac = AblationConfig(variants=(recipe,), seeds=(0, 1, 2), backends=(engine, *(e for e in ENGINES if e != engine)),
                    terrains=100, num_envs=64, episode_length=1000, jobs=3)
jobs = []
for arg in sys.argv[5:]:
    seed, second = arg.split(":", 1)
    if pretrained.is_spec(second):  # train_runs copies its start by path
        out.mkdir(parents=True, exist_ok=True)
        start = out / f"init_s{seed}.pt"
        torch.save(pretrained.checkpoint_dict(second), start)
    elif Path(second).exists():
        start = checkpoint_path(Path(second))
    else:  # checkpoint_path passes a missing path through to the loader
        sys.exit(f"finish_stage.py: second-stage run or checkpoint {second!r} (seed {seed}) does not exist")
    cfg = ac.train_config(recipe, int(seed), init_from=str(start))
    jobs.append((out / "runs" / run_name(f"{recipe}-{engine}-finish", int(seed)),
                 replace(cfg, total_steps=steps, save_interval=5)))
with JobRunner(num_cpus=len(jobs), in_process=False, what="runs") as runner:
    for (run, _), summary in zip(jobs, train_runs(jobs, runner)):
        print(run.name, summary, flush=True)
