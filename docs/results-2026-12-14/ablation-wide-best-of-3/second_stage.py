"""Trains the second stage of `wide-staged-long-averaged-best-of-3` for the seeds whose s + 2000 candidate
won on validation, with the ablation's own settings (`AblationConfig.train_config`, `train_runs`, one
unit per CPU on a local Ray instance), into OUT/runs/wide-staged-long-averaged-best-of-3_sS:

    python second_stage.py OUT SEED:FIRST_STAGE_RUN [SEED:FIRST_STAGE_RUN ...]

Session 24 ran `python second_stage.py STAGE2 2:DIR24/runs/wide_s2002`. `skatesim ablation --variants
wide-staged-long-averaged-best-of-3` does the same and more (it also trains the six first stages of
seeds s and s + 1000, which were session 20's and are reproducible, so they were not trained again)."""
import sys
from pathlib import Path

from skatesim.train.ablation import AblationConfig, run_name
from skatesim.train.jobs import JobRunner
from skatesim.train.runner import checkpoint_path
from skatesim.train.runs import train_runs

V = "wide-staged-long-averaged-best-of-3"
ac = AblationConfig(variants=(V,), seeds=(0, 1, 2), backends=("mujoco", "pybullet", "warp"), terrains=100,
                    num_envs=64, episode_length=1000, jobs=3)
out, jobs = Path(sys.argv[1]), []
for arg in sys.argv[2:]:
    seed, first = arg.split(":", 1)
    jobs.append((out / "runs" / run_name(V, int(seed)),
                 ac.train_config(V, int(seed), init_from=str(checkpoint_path(Path(first))))))
with JobRunner(num_cpus=len(jobs), in_process=False, what="runs") as runner:
    for (run, _), summary in zip(jobs, train_runs(jobs, runner)):
        print(run.name, summary, flush=True)
