"""Training and evaluation on one torch thread against one per core, on an idle machine and
with one core taken by another process, in one run.

    python benchmarks/bench_threads.py [--steps 30720] [--episodes 16] [--out DIR]

Why one thread is the default (``TrainConfig.torch_threads``, ``evaluate(torch_threads=...)``):
the policy's matrices are too small to gain from a second thread, and torch's threads wait for
one another at every operation, so one of them on a core that something else is using (the
simulator, another run, a browser) stalls them all. Each cell is a fresh process, so its thread
pools start clean: ``skatesim train --set torch_threads=N`` (the default skate-to-goal run, 64
MuJoCo envs on one MuJoCo thread per core) and ``evaluate(..., torch_threads=N)`` of the shipped
policy (timed on a second call, after the first has compiled the model). "busy" runs a process
spinning on one core beside the cell. The ratio is the rate on one thread over the rate on one
per core; above 1, one thread is faster.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

POLICY = "pretrained:goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3"
EVAL = """
import json, sys, time
from skatesim.train.evaluation.evaluate import evaluate
threads, episodes = int(sys.argv[1]), int(sys.argv[2])
evaluate({policy!r}, episodes=episodes, stochastic=True, torch_threads=threads)
t0 = time.perf_counter()
evaluate({policy!r}, episodes=episodes, stochastic=True, torch_threads=threads)
print(json.dumps({{"eval_s": time.perf_counter() - t0}}))
"""


def train_rate(threads: int, steps: int, work: Path) -> float:
    """Env steps/s of a fresh ``skatesim train`` process on ``threads`` torch threads."""
    out = work / f"train_{threads}_{len(list(work.iterdir()))}"
    res = subprocess.run([sys.executable, "-m", "skatesim.cli", "train", "--task", "skate-to-goal", "--system", "fs-cs",
                          "--backend", "mujoco", "--steps", str(steps), "--num-envs", "64", "--quiet",
                          "--set", f"torch_threads={threads}", "--out", str(out)],
                         capture_output=True, text=True, check=True)
    return float(json.loads(res.stdout.strip().splitlines()[-1])["steps_per_s"])


def eval_seconds(threads: int, episodes: int) -> float:
    """Seconds a fresh process takes to evaluate the shipped policy on ``threads`` torch threads."""
    res = subprocess.run([sys.executable, "-c", EVAL.format(policy=POLICY), str(threads), str(episodes)],
                         capture_output=True, text=True, check=True)
    return float(json.loads(res.stdout.strip().splitlines()[-1])["eval_s"])


def measure(load: str, threads: int, steps: int, episodes: int, work: Path) -> dict:
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if load == "busy" else None
    try:
        return {"load": load, "torch_threads": threads, "train_steps_per_s": round(train_rate(threads, steps, work), 1),
                "eval_s": round(eval_seconds(threads, episodes), 2)}
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=30720, help="env steps per training cell (15 PPO updates)")
    ap.add_argument("--episodes", type=int, default=16, help="episodes per evaluation cell")
    ap.add_argument("--out", type=Path, default=None, help="also write threads.json here")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    if cores < 2:
        sys.exit("bench_threads.py: this machine has one core, so one thread per core is one thread")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-threads-") as tmp:
        for load in ("idle", "busy"):
            for threads in (1, cores):
                rows.append(measure(load, threads, args.steps, args.episodes, Path(tmp)))
                r = rows[-1]
                print(f"{load:4s}  torch threads {threads}:  train {r['train_steps_per_s']:7.1f} steps/s   "
                      f"eval {r['eval_s']:6.2f} s", flush=True)
    ratios = {}
    for load in ("idle", "busy"):
        one, per_core = (next(r for r in rows if r["load"] == load and r["torch_threads"] == t) for t in (1, cores))
        ratios[load] = {"train": round(one["train_steps_per_s"] / per_core["train_steps_per_s"], 2),
                        "eval": round(per_core["eval_s"] / one["eval_s"], 2)}
        print(f"{load}: one thread / {cores} threads = train x{ratios[load]['train']}, eval x{ratios[load]['eval']}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "threads.json").write_text(json.dumps({"cores": cores, "rows": rows, "ratios": ratios}, indent=1))


if __name__ == "__main__":
    main()
