"""Trains a best-of-n recipe's second stage for the seeds whose newest first-stage candidate won on
validation, with the ablation's own settings (`AblationConfig.train_config`, `train_runs`, one unit
per CPU on a local Ray instance), into OUT/runs/RECIPE_sS:

    python second_stage.py RECIPE OUT SEED:FIRST_STAGE_RUN [SEED:FIRST_STAGE_RUN ...]

Session 24 ran `python second_stage.py wide-staged-long-averaged-best-of-3 STAGE2 2:DIR24/runs/wide_s2002`.
`skatesim ablation --variants RECIPE` does the same and more: it also trains every first-stage candidate,
where these sessions trained only the new ones (the others are reproducible runs of earlier sessions)."""
import sys
from pathlib import Path

from skatesim.train.experiments.ablation_plan import AblationConfig, run_name
from skatesim.train.jobs.units import JobRunner
from skatesim.train.runs.checkpoints import checkpoint_path
from skatesim.train.jobs.training import train_runs

USAGE = "usage: python second_stage.py RECIPE OUT SEED:FIRST_STAGE_RUN [SEED:FIRST_STAGE_RUN ...]"
if len(sys.argv) < 4 or any(":" not in a or not a.split(":", 1)[0].isdigit() for a in sys.argv[3:]):
    sys.exit(f"{USAGE}\n(got {sys.argv[1:]}: each run after OUT is SEED:PATH, SEED a training seed)")
recipe, out = sys.argv[1], Path(sys.argv[2])
ac = AblationConfig(variants=(recipe,), seeds=(0, 1, 2), backends=("mujoco", "pybullet", "warp"), terrains=100,
                    num_envs=64, episode_length=1000, jobs=3)
jobs = []
for arg in sys.argv[3:]:
    seed, first = arg.split(":", 1)
    if not Path(first).exists():  # checkpoint_path passes a missing path through to the loader
        sys.exit(f"second_stage.py: first-stage run or checkpoint {first!r} (seed {seed}) does not exist")
    jobs.append((out / "runs" / run_name(recipe, int(seed)),
                 ac.train_config(recipe, int(seed), init_from=str(checkpoint_path(Path(first))))))
with JobRunner(num_cpus=len(jobs), in_process=False, what="runs") as runner:
    for (run, _), summary in zip(jobs, train_runs(jobs, runner)):
        print(run.name, summary, flush=True)
